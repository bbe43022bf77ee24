"""Thermal shape fluctuations of a quasi-spherical vesicle: spectrum, relaxation and sampling.

Units: lengths by R, the radius of the sphere of the vesicle's volume (a = R (1 + Delta/8 pi) to
first order in the excess area), energies by kappa (so ``kT`` is k_B T / kappa), time by
mu_out R^3 / kappa, tension sigma_bar = sigma R^2 / kappa. The shape is r = R (1 + sum u_lm Y_lm)
with orthonormal harmonics and the area kept in the mean by the tension (Milner & Safran 1987;
Seifert 1999):

    energy        (1/2) sum_lm E_l |u_lm|^2,  E_l = (l - 1)(l + 2)(l (l + 1) + sigma_bar)
    equipartition <|u_lm|^2> = kT / E_l (every real mode; l >= 2)
    relaxation    du_lm/dt = -Gamma_l u_lm + noise,  Gamma_l = E_l l (l + 1) / Z_l(lambda),
                  Z_l = (2 l^3 + 3 l^2 + 4) + (2 l^3 + 3 l^2 - 5) lambda
    excess area   Delta = A/R^2 - 4 pi = sum_lm (l - 1)(l + 2)/2 |u_lm|^2,
                  whose mean kT sum_{l=2..l_cut} (2 l + 1) / (2 (l (l + 1) + sigma_bar)) fixes sigma_bar.

Z_l gives the l = 2 relaxation factor 1/(32 + 23 lambda) of the paper and Milner & Safran's
(2l + 1)(2 l^2 + 2 l - 1) at lambda = 1. The equatorial contour r(phi) = R (1 + sum_q c_q e^{i q phi})
of the fluctuating shape has (Gracia et al. 2010; Faizi et al. 2020)

    <|c_q|^2> = sum_{l >= max(q, 2)} (N_lq P_l^q(0))^2 kT / E_l,

and a camera that integrates over an exposure tau sees each mode's variance times
f(Gamma_l tau) = 2 (x - 1 + e^{-x}) / x^2 (the time average of an Ornstein-Uhlenbeck process;
Pecreaux et al. 2004). docs/flicker.md has the derivations' references and the tests.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq
from scipy.special import sph_harm_y

SIGMA_MIN = -6.0         # sigma_bar > -6: the l = 2 modes' energy vanishes at -6
L_CUT_DEFAULT = 1000     # modes that store area: up to about R / 10 nm for R = 10 um


def bending_eigenvalue(l, sigma_bar: float) -> np.ndarray:
    """E_l = (l - 1)(l + 2)(l (l + 1) + sigma_bar): energy of mode l in units of kappa."""
    l = np.asarray(l, float)
    return (l - 1.0) * (l + 2.0) * (l * (l + 1.0) + sigma_bar)


def mode_drag(l, lam: float = 1.0) -> np.ndarray:
    """Z_l / (l (l + 1)): the viscous resistance of mode l (Gamma_l = E_l / this)."""
    l = np.asarray(l, float)
    return ((2 * l ** 3 + 3 * l ** 2 + 4) + (2 * l ** 3 + 3 * l ** 2 - 5) * lam) / (l * (l + 1.0))


def relaxation_rate(l, sigma_bar: float, lam: float = 1.0) -> np.ndarray:
    """Gamma_l = E_l l (l + 1) / Z_l, in units of kappa / (mu_out R^3)."""
    return bending_eigenvalue(l, sigma_bar) / mode_drag(l, lam)


def mode_variance(l, sigma_bar: float, kT: float) -> np.ndarray:
    """<u_lm^2> = kT / E_l of every real mode of degree l (kT in units of kappa)."""
    return kT / bending_eigenvalue(l, sigma_bar)


def exposure_factor(x) -> np.ndarray:
    """f(x) = 2 (x - 1 + e^{-x}) / x^2, x = Gamma tau: the variance kept by a time average over tau."""
    x = np.asarray(x, float)
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    f = 2.0 * (xs + np.expm1(-xs)) / xs ** 2
    return np.where(small, 1.0 - x / 3.0 + x ** 2 / 12.0, f)


def _check_sigma(sigma_bar: float) -> None:
    if not sigma_bar > SIGMA_MIN:
        raise ValueError(f"sigma_bar: must be > {SIGMA_MIN} (the l = 2 modes are unstable below), got {sigma_bar}")


def thermal_excess_area(sigma_bar: float, kT: float, l_cut: int = L_CUT_DEFAULT) -> float:
    """Mean excess area stored by the modes l = 2..l_cut: kT sum (2l + 1) / (2 (l (l + 1) + sigma_bar))."""
    _check_sigma(sigma_bar)
    l = np.arange(2, int(l_cut) + 1, dtype=float)
    return float(kT * np.sum((2 * l + 1) / (2 * (l * (l + 1) + sigma_bar))))


def tension_from_excess_area(delta: float, kT: float, l_cut: int = L_CUT_DEFAULT) -> float:
    """sigma_bar whose thermal modes store the mean excess area delta (root of thermal_excess_area)."""
    if not delta > 0:
        raise ValueError(f"delta: the excess area must be > 0, got {delta}")
    if not kT > 0:
        raise ValueError(f"kT: must be > 0 (in units of kappa), got {kT}")
    f = lambda s: thermal_excess_area(SIGMA_MIN + np.exp(s), kT, l_cut) - delta   # noqa: E731
    lo, hi = -30.0, 60.0
    if f(hi) > 0:
        raise ValueError(f"delta = {delta:.3g} is below what the modes store at sigma_bar = e^60: "
                         "no finite tension")
    return float(SIGMA_MIN + np.exp(brentq(f, lo, hi, xtol=1e-12, rtol=1e-13)))


@lru_cache(maxsize=512)
def _equator_weights(q: int, l_max: int, section: float) -> tuple[np.ndarray, np.ndarray]:
    """(l, g_lq^2) for l = max(q, 2)..l_max: g_lq = N_lq P_l^q(0), or with an optical section
    of Gaussian axial width ``section`` (units of R) its average over z = cos(theta) with weight
    exp(-z^2 / 2 section^2) (Gauss-Hermite, 96 nodes): what a contour imaged through a finite
    depth of field sees of mode (l, q)."""
    l = np.arange(max(q, 2), l_max + 1)
    if section <= 0:
        l = l[(l + q) % 2 == 0]           # the odd ones vanish on the equator
        return l, np.abs(sph_harm_y(l, q, np.pi / 2, 0.0)) ** 2
    x, w = np.polynomial.hermite.hermgauss(96)
    z = np.sqrt(2.0) * section * x
    keep = np.abs(z) < 1.0
    z, w = z[keep], w[keep] / w[keep].sum()
    g = sph_harm_y(l[:, None], q, np.arccos(z)[None, :], 0.0).real @ w
    return l, g ** 2


def equatorial_spectrum(q, sigma_bar: float, kT: float, *, lam: float = 1.0, exposure: float = 0.0,
                        section: float = 0.0, l_max: int = 500) -> np.ndarray:
    """<|c_q|^2> of the equatorial contour for each q >= 2, optionally averaged over an exposure
    and over an optical section.

    exposure: integration time in units of mu_out R^3 / kappa (0: instantaneous); section:
    Gaussian sigma of the focal plane's axial weight in units of R (0: the equator itself).
    """
    _check_sigma(sigma_bar)
    if not section >= 0:
        raise ValueError(f"section: must be >= 0 (units of R), got {section}")
    qs = np.atleast_1d(np.asarray(q, int))
    if np.any(qs < 2):
        raise ValueError("q: the contour modes must be >= 2 (q = 0, 1 are size and position)")
    out = np.empty(qs.size)
    sec = round(float(section), 12)
    for i, qi in enumerate(qs):
        l, w = _equator_weights(int(qi), int(l_max), sec)
        var = mode_variance(l, sigma_bar, kT)
        if exposure > 0:
            var = var * exposure_factor(relaxation_rate(l, sigma_bar, lam) * exposure)
        out[i] = np.sum(w * var)
    return out if np.ndim(q) else out[0]


def _integral_variance(x: np.ndarray) -> np.ndarray:
    """2x - 3 + 4 e^{-x} - e^{-2x} = sum_{k>=3} (4 (-1)^k - (-2)^k) x^k / k!, the series below x = 1
    (the closed form loses every digit to cancellation as x -> 0)."""
    x = np.asarray(x, float)
    xs = np.minimum(x, 1.0)
    term = xs ** 3 / 6.0
    total = np.zeros_like(xs)
    for k in range(3, 40):
        total += (4.0 * (-1) ** k - (-2.0) ** k) * term
        term = term * xs / (k + 1)
    return np.where(x < 1.0, total, 2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x))


@dataclass
class ThermalModes:
    """Real spherical-harmonic modes l = 2..l_max as independent Ornstein-Uhlenbeck processes.

    Starts from the stationary distribution at ``sigma_bar``; ``advance`` and ``exposure_mean``
    sample exactly (no time-step error) for the rates at the given tension.
    """

    l: np.ndarray
    sigma_bar: float
    kT: float
    lam: float = 1.0
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    u: np.ndarray = field(default=None)   # type: ignore[assignment]

    def __post_init__(self) -> None:
        _check_sigma(self.sigma_bar)
        self.l = np.asarray(self.l)
        if self.u is None:
            self.u = np.sqrt(self.variance) * self.rng.standard_normal(self.l.size)

    @property
    def variance(self) -> np.ndarray:
        return mode_variance(self.l, self.sigma_bar, self.kT)

    @property
    def rate(self) -> np.ndarray:
        return relaxation_rate(self.l, self.sigma_bar, self.lam)

    def advance(self, dt: float) -> None:
        """u(t + dt) = u e^{-Gamma dt} + sqrt(v (1 - e^{-2 Gamma dt})) xi."""
        if dt <= 0:
            return
        e = np.exp(-self.rate * dt)
        self.u = self.u * e + np.sqrt(self.variance * -np.expm1(-2.0 * self.rate * dt)) \
            * self.rng.standard_normal(self.u.size)

    def exposure_mean(self, tau: float) -> np.ndarray:
        """Advance by tau and return the time average of u over it, sampled jointly with u(t + tau).

        Given u0, (u(tau), I = int_0^tau u dt) is Gaussian with means u0 e^{-x}, u0 (1 - e^{-x}) / Gamma,
        Var u = v (1 - e^{-2x}), Var I = v (2x - 3 + 4 e^{-x} - e^{-2x}) / Gamma^2,
        Cov = v (1 - e^{-x})^2 / Gamma, x = Gamma tau.
        """
        if tau <= 0:
            return self.u.copy()
        g, v = self.rate, self.variance
        x = g * tau
        em = np.exp(-x)
        var_u = v * -np.expm1(-2 * x)
        var_i = v * _integral_variance(x) / g ** 2
        cov = v * np.expm1(-x) ** 2 / g
        z1, z2 = self.rng.standard_normal((2, self.u.size))
        su = np.sqrt(var_u)
        safe = np.where(su > 0, su, 1.0)
        u_new = self.u * em + su * z1
        k = cov / safe                                                       # Cholesky of the 2 x 2
        integral = self.u * -np.expm1(-x) / g + k * z1 + np.sqrt(np.maximum(var_i - k ** 2, 0.0)) * z2
        self.u = u_new
        return integral / tau
