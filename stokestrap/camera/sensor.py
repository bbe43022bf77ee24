"""Camera sensor: expected photons per pixel -> digital frame (ADU).

electrons ~ Poisson(QE * photons + dark * t) (shot noise), + Normal(0, read_noise_e),
clipped to [0, full_well_e]; ADU = round(offset + gain * electrons), clipped to
[0, 2^bit_depth - 1]. Noise models: "poisson" exact (numpy Generator, the slowest); "gaussian" the
normal approximation N(lam, lam + read^2); "auto" (default), one fused numba pass over the
frame fed by 128 random bits per pixel from a SplitMix64 stream seeded by the numpy Generator
(so a seed still fixes the frame): exact Poisson by inversion of
the CDF where the mean is below 30 e- (plus read noise from a 64-bit binomial), elsewhere
lam + sqrt(lam + read^2) * (B - 64)/sqrt(32) with B the number of set bits in the 128 bits
(Binomial(128, 1/2): exact mean and variance, skewness 0 against Poisson's 1/sqrt(lam) < 0.18,
excess kurtosis -1/64, steps of 0.18 sigma), then clipping, gain, offset and rounding; it is
the fast one (timings: docs/imaging.md, "Renderer" and "Speed").
"""
from __future__ import annotations

import numba
import numpy as np

POISSON_EXACT_BELOW_E = 30.0


def expected_electrons(photons: np.ndarray, qe: float, dark_e: float) -> np.ndarray:
    """Mean electrons per pixel, QE * photons + dark, float32 (photons is overwritten)."""
    photons *= np.float32(qe)
    photons += np.float32(dark_e)
    return photons


def digitise(electrons: np.ndarray, *, gain: float, offset: float, full_well: float,
             max_adu: int) -> np.ndarray:
    """ADU = round(offset + gain * clip(e, 0, full_well)), clipped to [0, max_adu]; uint8/uint16."""
    np.clip(electrons, 0.0, full_well, out=electrons)
    electrons *= np.float32(gain)
    electrons += np.float32(offset)
    np.clip(electrons, 0.0, float(max_adu), out=electrons)
    dtype = np.uint8 if max_adu <= 255 else np.uint16
    return np.rint(electrons, out=electrons).astype(dtype)


def add_noise(lam_e: np.ndarray, rng: np.random.Generator, read_noise_e: float,
              model: str = "auto") -> np.ndarray:
    """Sample electrons for mean lam_e (float32, modified in place and returned)."""
    if model == "none":
        return lam_e
    if model == "poisson":
        e = rng.poisson(lam_e).astype(np.float32)
        if read_noise_e > 0:
            e += np.float32(read_noise_e) * rng.standard_normal(e.shape, dtype=np.float32)
        return e
    if model == "gaussian":
        z = rng.standard_normal(lam_e.shape, dtype=np.float32)
        z *= np.sqrt(lam_e + np.float32(read_noise_e ** 2))
        z += lam_e
        return z
    if model != "auto":
        raise ValueError(f"noise: must be 'auto', 'poisson', 'gaussian' or 'none', got {model!r}")
    low = lam_e < POISSON_EXACT_BELOW_E
    n_low = int(np.count_nonzero(low))
    lam_low = lam_e[low] if n_low else None
    bits = rng.bit_generator.random_raw(2 * lam_e.size).reshape(2, -1)
    z = np.empty_like(lam_e)
    _binomial_normal(bits[0], bits[1], lam_e.ravel(), np.float32(read_noise_e ** 2), z.reshape(-1))
    if n_low:
        e_low = rng.poisson(lam_low).astype(np.float32)
        if read_noise_e > 0:
            e_low += np.float32(read_noise_e) * rng.standard_normal(n_low, dtype=np.float32)
        z[low] = e_low
    return z


@numba.njit(cache=True, inline="always")
def _popcount64(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@numba.njit(cache=True)
def _binomial_normal(b0, b1, lam, read2, out):
    """out = lam + sqrt(lam + read2) * (popcount(b0) + popcount(b1) - 64) / sqrt(32)."""
    k = np.float32(1.0 / np.sqrt(32.0))
    for i in range(lam.size):
        c = np.float32(_popcount64(b0[i]) + _popcount64(b1[i])) - np.float32(64.0)
        out[i] = lam[i] + c * k * np.sqrt(lam[i] + read2)


@numba.njit(cache=True, inline="always")
def _splitmix64(state):
    """SplitMix64 (Steele, Lea, Flood 2014): returns (new state, 64 random bits)."""
    state = state + np.uint64(0x9E3779B97F4A7C15)
    z = state
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return state, z ^ (z >> np.uint64(31))


@numba.njit(cache=True)
def _auto_frame(photons, qe, dark, read_sd, gain, offset, full_well, max_adu, seed, out):
    """Fused sensor pass for noise "auto" (see module docstring); photons and out are flat.

    The 128 bits per pixel come from a SplitMix64 stream seeded by the caller's Generator.
    """
    k128 = np.float32(1.0 / np.sqrt(32.0))
    k64 = np.float32(0.25)
    read2 = np.float32(read_sd * read_sd)
    state = np.uint64(seed)
    for i in range(photons.size):
        state, b0 = _splitmix64(state)
        state, b1 = _splitmix64(state)
        lam = np.float32(qe) * photons[i] + np.float32(dark)
        if lam < POISSON_EXACT_BELOW_E:
            u = np.float64(b0 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            p = np.exp(-np.float64(lam))
            F = p
            k = 0
            while u > F and k < 400:
                k += 1
                p *= lam / k
                F += p
            e = np.float32(k) + np.float32(read_sd) * k64 * (np.float32(_popcount64(b1)) - np.float32(32.0))
        else:
            c = np.float32(_popcount64(b0) + _popcount64(b1)) - np.float32(64.0)
            e = lam + c * k128 * np.sqrt(lam + read2)
        if e < 0:
            e = 0.0
        elif e > full_well:
            e = full_well
        a = offset + gain * e
        if a > max_adu:
            a = max_adu
        out[i] = round(a)          # half to even, as np.rint: no bias on the ties of a discrete e


def auto_frame(photons: np.ndarray, rng: np.random.Generator, *, qe: float, dark_e: float,
               read_noise_e: float, gain: float, offset: float, full_well: float,
               max_adu: int) -> np.ndarray:
    """Expected photons (H, W) -> noisy digital frame in one pass (noise model "auto")."""
    seed = int(rng.integers(0, 2 ** 63 - 1))
    out = np.empty(photons.shape, np.uint8 if max_adu <= 255 else np.uint16)
    _auto_frame(np.ascontiguousarray(photons, dtype=np.float32).reshape(-1), float(qe), float(dark_e),
                float(read_noise_e), float(gain), float(offset), float(full_well), float(max_adu),
                seed, out.reshape(-1))
    return out
