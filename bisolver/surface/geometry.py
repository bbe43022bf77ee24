"""First-order geometry of a closed triangle mesh (no curvature here; see ``curvature``).

All quantities are in the solver's units (lengths by a = sqrt(A/4 pi)).
"""
from __future__ import annotations

import numba as nb
import numpy as np


def face_vectors(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Twice-area normal of each face, (x1 - x0) x (x2 - x0), shape (M, 3).

    The cross product written out (the same operations as np.cross, whose axis handling
    cost 0.3 ms per call at level 3, ten calls per time step)."""
    v = np.asarray(v, dtype=float)
    x0 = v[f[:, 0]]
    a = v[f[:, 1]] - x0
    b = v[f[:, 2]] - x0
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area of each triangle, (M,)."""
    return 0.5 * np.linalg.norm(face_vectors(v, f), axis=1)


def face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit outward normal of each triangle, (M, 3)."""
    c = face_vectors(v, f)
    return c / np.linalg.norm(c, axis=1)[:, None]


def vertex_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas: one third of the area of every incident triangle, (N,).

    They sum exactly to the total area.
    """
    a = face_areas(v, f) / 3.0
    return np.bincount(np.asarray(f).reshape(-1), np.repeat(a, 3), len(v))


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit vertex normals, area-weighted average of the incident face normals, (N, 3)."""
    c = face_vectors(v, f)
    idx = np.asarray(f).reshape(-1)
    out = np.stack([np.bincount(idx, np.repeat(c[:, d], 3), len(v)) for d in range(3)], axis=1)
    return out / np.linalg.norm(out, axis=1)[:, None]


def total_area(v: np.ndarray, f: np.ndarray) -> float:
    """Surface area A = sum of triangle areas."""
    return float(face_areas(v, f).sum())


def enclosed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Enclosed volume V = (1/6) sum x0 . ((x1 - x0) x (x2 - x0)) (divergence theorem)."""
    return float(np.einsum("ij,ij->", v[f[:, 0]], face_vectors(v, f)) / 6.0)


def reduced_volume(area: float, volume: float) -> float:
    """nu = 3 V sqrt(4 pi) / A**1.5 (1 for a sphere)."""
    return float(3.0 * volume * np.sqrt(4.0 * np.pi) / area ** 1.5)


def equivalent_radius(area: float) -> float:
    """a = sqrt(A / 4 pi)."""
    return float(np.sqrt(area / (4.0 * np.pi)))


def area_centroid(v: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Area centroid (3,) sum_i w_i x_i / sum_i w_i of vertices with area weights w (N,)."""
    w = np.asarray(weights, dtype=float)[:, None]
    return (w * v).sum(axis=0) / w.sum()


def lengths(v: np.ndarray) -> tuple[float, float, float]:
    """Extents (lx, ly, lz) of the vertices along x, y, z: max minus min of the coordinates.

    They undershoot the surface's extents by O(h^2); ``extents.surface_lengths`` corrects that."""
    ext = v.max(axis=0) - v.min(axis=0)
    return float(ext[0]), float(ext[1]), float(ext[2])


def triangle_angles(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Interior angles (M, 3) in radians; angle k sits at vertex f[:, k]."""
    out = np.empty((len(f), 3))
    for k in range(3):
        p = v[f[:, k]]
        a = v[f[:, (k + 1) % 3]] - p
        b = v[f[:, (k + 2) % 3]] - p
        cosang = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        out[:, k] = np.arccos(np.clip(cosang, -1.0, 1.0))
    return out


@nb.njit(cache=True)
def _area_volume_and_gradients(v: np.ndarray, f: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Area A = sum |c_q| / 2 and volume V = sum x0 . (x1 x x2) / 6 of the mesh with their exact
    nodal gradients: dA/dx_k = n_q x (x_{k+2} - x_{k+1}) / 2, dV/dx_k = x_{k+1} x x_{k+2} / 6
    (c_q = (x1 - x0) x (x2 - x0), n_q = c_q / |c_q|; indices k mod 3 within each face)."""
    gA = np.zeros_like(v)
    gV = np.zeros_like(v)
    area = 0.0
    vol = 0.0
    for q in range(f.shape[0]):
        i0, i1, i2 = f[q, 0], f[q, 1], f[q, 2]
        e1x, e1y, e1z = v[i1, 0] - v[i0, 0], v[i1, 1] - v[i0, 1], v[i1, 2] - v[i0, 2]
        e2x, e2y, e2z = v[i2, 0] - v[i0, 0], v[i2, 1] - v[i0, 1], v[i2, 2] - v[i0, 2]
        cx, cy, cz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        norm = np.sqrt(cx * cx + cy * cy + cz * cz)
        area += 0.5 * norm
        vol += (v[i0, 0] * (v[i1, 1] * v[i2, 2] - v[i1, 2] * v[i2, 1])
                + v[i0, 1] * (v[i1, 2] * v[i2, 0] - v[i1, 0] * v[i2, 2])
                + v[i0, 2] * (v[i1, 0] * v[i2, 1] - v[i1, 1] * v[i2, 0])) / 6.0
        nx, ny, nz = cx / norm, cy / norm, cz / norm
        for k in range(3):
            i, a, b = f[q, k], f[q, (k + 1) % 3], f[q, (k + 2) % 3]
            dx, dy, dz = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1], v[b, 2] - v[a, 2]
            gA[i, 0] += 0.5 * (ny * dz - nz * dy)
            gA[i, 1] += 0.5 * (nz * dx - nx * dz)
            gA[i, 2] += 0.5 * (nx * dy - ny * dx)
            gV[i, 0] += (v[a, 1] * v[b, 2] - v[a, 2] * v[b, 1]) / 6.0
            gV[i, 1] += (v[a, 2] * v[b, 0] - v[a, 0] * v[b, 2]) / 6.0
            gV[i, 2] += (v[a, 0] * v[b, 1] - v[a, 1] * v[b, 0]) / 6.0
    return area, vol, gA, gV


def area_volume_and_gradients(v: np.ndarray, f: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(area, volume, d area/dx (N, 3), d volume/dx (N, 3)) of the mesh in one pass."""
    return _area_volume_and_gradients(np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64))


@nb.njit(cache=True)
def _max_corner_cosine(v: np.ndarray, f: np.ndarray) -> float:
    """Largest cosine of any interior triangle angle (the smallest angle's)."""
    best = -1.0
    for q in range(f.shape[0]):
        for k in range(3):
            p, a, b = f[q, k], f[q, (k + 1) % 3], f[q, (k + 2) % 3]
            ax, ay, az = v[a, 0] - v[p, 0], v[a, 1] - v[p, 1], v[a, 2] - v[p, 2]
            bx, by, bz = v[b, 0] - v[p, 0], v[b, 1] - v[p, 1], v[b, 2] - v[p, 2]
            c = (ax * bx + ay * by + az * bz) / (np.sqrt(ax * ax + ay * ay + az * az) * np.sqrt(bx * bx + by * by + bz * bz))
            if c > best:
                best = c
    return best


def min_angle_deg(v: np.ndarray, f: np.ndarray) -> float:
    """Smallest interior angle of the mesh in degrees (a mesh-quality monitor)."""
    c = _max_corner_cosine(np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64))
    return float(np.degrees(np.arccos(min(1.0, max(-1.0, c)))))


def project_area_volume(v: np.ndarray, f: np.ndarray, area0: float, volume0: float, iters: int = 3) -> np.ndarray:
    """Smallest displacement along the constraint gradients restoring area and volume (Newton)."""
    return area_volume_projection(v, f, area0, volume0, iters)[0]


def area_volume_projection(v: np.ndarray, f: np.ndarray, area0: float, volume0: float,
                           iters: int = 3) -> tuple[np.ndarray, float, float]:
    """``project_area_volume``'s result and the area and volume of v it started from."""
    x = np.array(v, dtype=float)
    start = None
    for _ in range(iters):
        area, vol, gA, gV = area_volume_and_gradients(x, f)   # one pass for all four
        if start is None:
            start = (float(area), float(vol))
        dA = area0 - area
        dV = volume0 - vol
        if abs(dA) < 1e-15 * area0 and abs(dV) < 1e-15 * volume0:
            break
        M = np.array([[np.sum(gA * gA), np.sum(gA * gV)], [np.sum(gV * gA), np.sum(gV * gV)]])
        # least squares: near a sphere the two gradients are almost parallel (nu -> 1)
        a, b = np.linalg.lstsq(M, np.array([dA, dV]), rcond=1e-10)[0]
        x = x + a * gA + b * gV
    return x, start[0], start[1]
