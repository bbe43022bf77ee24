"""First-order geometry of a closed triangle mesh (no curvature here; see ``curvature``).

All quantities are in the solver's units (lengths by a = sqrt(A/4 pi)).
"""
from __future__ import annotations

import numpy as np


def face_vectors(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Twice-area normal of each face, (x1 - x0) x (x2 - x0), shape (M, 3)."""
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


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
    out = np.zeros(len(v))
    for k in range(3):
        np.add.at(out, f[:, k], a)
    return out


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit vertex normals, area-weighted average of the incident face normals, (N, 3)."""
    c = face_vectors(v, f)
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, f[:, k], c)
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


def min_angle_deg(v: np.ndarray, f: np.ndarray) -> float:
    """Smallest interior angle of the mesh in degrees (a mesh-quality monitor)."""
    return float(np.degrees(triangle_angles(v, f).min()))
