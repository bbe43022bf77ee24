"""A latitude-longitude triangle mesh of a star-shaped surface r(theta, phi), with a real
spherical-harmonic expansion of the radius evaluated on it by one FFT per ring.

The radius is r(n) = r0(n) + sum_{l=2..L} sum_m c_lm Y_lm(n) in the orthonormal real basis
    Y_l0 = N_l0 P_l(cos theta),  Y_lm^c = sqrt(2) N_lm P_l^m(cos theta) cos(m phi),
    Y_lm^s = sqrt(2) N_lm P_l^m(cos theta) sin(m phi),   N_lm^2 = (2l+1)/(4 pi) (l-m)!/(l+m)!
(so that the integral of Y Y' over the unit sphere is the Kronecker delta). The mesh has a vertex
at each pole and ``n_theta - 1`` rings of ``n_phi`` vertices at theta_i = pi i / n_theta,
which keeps its resolution in the equatorial plane uniform (the plane a microscope images).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import sph_harm_y


def real_sh_index(l_min: int, l_max: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(l, m, kind) of the real modes l_min..l_max: kind 0 for m = 0 and for the cos part, 1 for sin.

    Order: for each l, m = 0, then (m, cos), (m, sin) for m = 1..l; (L+1)^2 - l_min^2 modes.
    """
    ls, ms, ks = [], [], []
    for l in range(l_min, l_max + 1):
        ls.append(l), ms.append(0), ks.append(0)
        for m in range(1, l + 1):
            ls += [l, l]
            ms += [m, m]
            ks += [0, 1]
    return np.array(ls), np.array(ms), np.array(ks)


@dataclass
class SphericalGrid:
    """Latitude-longitude mesh of the unit sphere and the real spherical harmonics l_min..l_max on it.

    n_phi must exceed 2 l_max (the ring FFT resolves m <= n_phi / 2 - 1).
    """

    l_max: int = 40
    n_theta: int = 128
    n_phi: int = 256
    l_min: int = 2
    l: np.ndarray = field(init=False, repr=False)
    m: np.ndarray = field(init=False, repr=False)
    kind: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.l_max, (int, np.integer)) and self.l_max >= self.l_min >= 0):
            raise ValueError(f"l_max: must be an integer >= l_min = {self.l_min}, got {self.l_max!r}")
        if not self.n_theta >= 4:
            raise ValueError(f"n_theta: must be >= 4, got {self.n_theta}")
        if not self.n_phi > 2 * self.l_max:
            raise ValueError(f"n_phi: must exceed 2 l_max = {2 * self.l_max}, got {self.n_phi}")
        self.l, self.m, self.kind = real_sh_index(self.l_min, self.l_max)
        self.theta = np.pi * np.arange(self.n_theta + 1) / self.n_theta          # poles included
        self.phi = 2.0 * np.pi * np.arange(self.n_phi) / self.n_phi
        # N_lm P_l^m(cos theta) for each ring and each (l, m >= 0), times sqrt 2 for m > 0
        lm = np.unique(np.column_stack([self.l, self.m]), axis=0)
        leg = sph_harm_y(lm[:, 0][None, :], lm[:, 1][None, :], self.theta[:, None], 0.0).real
        leg *= np.where(lm[:, 1] > 0, np.sqrt(2.0), 1.0)[None, :]
        self._lm = lm
        self._legendre = leg                                   # (n_theta + 1, n_lm)
        self._col = {tuple(p): i for i, p in enumerate(lm)}
        self._cos_cols = np.array([self._col[(l, m)] for l, m in zip(self.l, self.m)])
        st, ct = np.sin(self.theta), np.cos(self.theta)
        self.ring_directions = np.stack([st[:, None] * np.cos(self.phi)[None, :],
                                         st[:, None] * np.sin(self.phi)[None, :],
                                         np.broadcast_to(ct[:, None], (self.n_theta + 1, self.n_phi))], axis=-1)
        self.faces = self._faces()

    @property
    def n_modes(self) -> int:
        return int(self.l.size)

    @property
    def n_vertices(self) -> int:
        return 2 + (self.n_theta - 1) * self.n_phi

    def _faces(self) -> np.ndarray:
        """Outward triangles: fans at the poles, two triangles per quad between rings."""
        P, R = self.n_phi, self.n_theta - 1
        ring = lambda i: 1 + (i - 1) * P + np.arange(P)            # noqa: E731  (ring i = 1..R)
        nxt = lambda a: np.roll(a, -1)                             # noqa: E731
        north, south = 0, 1 + R * P
        f = [np.column_stack([np.full(P, north), ring(1), nxt(ring(1))])]
        for i in range(1, R):
            a, b = ring(i), ring(i + 1)
            f.append(np.column_stack([a, b, nxt(b)]))
            f.append(np.column_stack([a, nxt(b), nxt(a)]))
        f.append(np.column_stack([ring(R), np.full(P, south), nxt(ring(R))]))
        return np.concatenate(f).astype(np.int64)

    def ring_radius(self, coef: np.ndarray) -> np.ndarray:
        """sum_lm c_lm Y_lm on every ring (n_theta + 1, n_phi) for coefficients in ``real_sh_index`` order."""
        c = np.asarray(coef, float)
        if c.shape != (self.n_modes,):
            raise ValueError(f"coef: must have shape ({self.n_modes},), got {c.shape}")
        n_m = self.l_max + 1
        A = np.zeros((len(self._lm), 2))
        A[self._cos_cols, self.kind] = c                 # (l, m) column, cos or sin part
        X = np.zeros((self.theta.size, self.n_phi // 2 + 1), complex)
        ms = self._lm[:, 1]
        # ring amplitudes of cos(m phi) and sin(m phi): sum over l of the Legendre factor times c
        cos_amp = np.zeros((self.theta.size, n_m))
        sin_amp = np.zeros((self.theta.size, n_m))
        for m in range(n_m):
            sel = ms == m
            cos_amp[:, m] = self._legendre[:, sel] @ A[sel, 0]
            sin_amp[:, m] = self._legendre[:, sel] @ A[sel, 1]
        X[:, :n_m] = 0.5 * self.n_phi * (cos_amp - 1j * sin_amp)
        X[:, 0] = self.n_phi * cos_amp[:, 0]
        return np.fft.irfft(X, n=self.n_phi, axis=1)

    def mesh(self, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (n_vertices, 3) of the surface with ring radii ``radius`` (n_theta + 1, n_phi), and faces."""
        p = self.ring_directions * np.asarray(radius)[..., None]
        v = np.concatenate([p[0, :1], p[1:-1].reshape(-1, 3), p[-1, :1]])
        return v, self.faces
