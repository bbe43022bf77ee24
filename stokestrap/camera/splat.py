"""Hot loops of the renderer (numba): area-weighted point sampling of a triangle mesh, splatted
bilinearly into a pixel grid.

Every triangle near the focal plane is cut into m^2 congruent sub-triangles (m from its edge
length in pixels over the sample spacing); each sub-triangle's centroid carries
area / m^2 * exp(-dz^2 / 2 sigma_z^2) of membrane. Bilinear splatting keeps the zeroth and
first moments of every sample exactly, so centroids are unbiased.
"""
from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _deposit(img, c, r, w):
    H, W = img.shape
    c0 = math.floor(c)
    r0 = math.floor(r)
    if c0 < 0 or r0 < 0 or c0 + 1 >= W or r0 + 1 >= H:
        return
    fc = c - c0
    fr = r - r0
    img[r0, c0] += w * (1.0 - fc) * (1.0 - fr)
    img[r0, c0 + 1] += w * fc * (1.0 - fr)
    img[r0 + 1, c0] += w * (1.0 - fc) * fr
    img[r0 + 1, c0 + 1] += w * fc * fr


@numba.njit(cache=True)
def splat_in_focus(col, row, dz, faces, pixel_um, sigma_z, z_cut, spacing_px, scale, img):
    """Add scale * dA * exp(-dz^2/2 sigma_z^2) of every membrane sample to img (in place).

    col, row: vertex positions in pixels; dz: vertex defocus in um; faces (M, 3).
    Returns the number of samples deposited.
    """
    inv2s2 = 0.5 / (sigma_z * sigma_z)
    n_samples = 0
    for f in range(faces.shape[0]):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        z0, z1, z2 = dz[i], dz[j], dz[k]
        if min(z0, min(z1, z2)) > z_cut or max(z0, max(z1, z2)) < -z_cut:
            continue
        # edge vectors in um
        ax = (col[j] - col[i]) * pixel_um
        ay = (row[j] - row[i]) * pixel_um
        az = z1 - z0
        bx = (col[k] - col[i]) * pixel_um
        by = (row[k] - row[i]) * pixel_um
        bz = z2 - z0
        nx = ay * bz - az * by
        ny = az * bx - ax * bz
        nz = ax * by - ay * bx
        area = 0.5 * math.sqrt(nx * nx + ny * ny + nz * nz)
        la = math.sqrt(ax * ax + ay * ay + az * az)
        lb = math.sqrt(bx * bx + by * by + bz * bz)
        cx = bx - ax
        cy = by - ay
        cz = bz - az
        lc = math.sqrt(cx * cx + cy * cy + cz * cz)
        emax = max(la, max(lb, lc)) / pixel_um
        m = int(math.ceil(emax / spacing_px))
        if m < 1:
            m = 1
        if m > 400:
            m = 400
        wsub = scale * area / (m * m)
        inv_m = 1.0 / m
        for a in range(m):
            for b in range(m - a):
                # upward sub-triangle centroid
                for up in range(2):
                    if up == 0:
                        u = (a + 1.0 / 3.0) * inv_m
                        v = (b + 1.0 / 3.0) * inv_m
                    else:
                        if a + b > m - 2:
                            continue
                        u = (a + 2.0 / 3.0) * inv_m
                        v = (b + 2.0 / 3.0) * inv_m
                    t = 1.0 - u - v
                    zz = t * z0 + u * z1 + v * z2
                    if zz > z_cut or zz < -z_cut:
                        continue
                    cc = t * col[i] + u * col[j] + v * col[k]
                    rr = t * row[i] + u * row[j] + v * row[k]
                    _deposit(img, cc, rr, wsub * math.exp(-zz * zz * inv2s2))
                    n_samples += 1
    return n_samples


@numba.njit(cache=True)
def splat_points(col, row, w, img):
    """Bilinear splat of weighted points (pixel coordinates) into img, in place."""
    for p in range(col.shape[0]):
        _deposit(img, col[p], row[p], w[p])


def face_centroids_areas(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangle centroids (M, 3) and areas (M,) in the units of v."""
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    return (p0 + p1 + p2) / 3.0, area
