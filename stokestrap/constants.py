"""Physical constants, unit conversions and the paper's material values, in SI units.

Seed paper (Methods): DOPC GUVs with kappa = 22.3 k_B T at 22 C, outer viscosity
mu_out = 0.030 Pa s, radii a = 5-25 um, periods T >= 2 s.

Unit conversions are named "<to>_PER_<from>": a length in um is ``x_m * UM_PER_M``, one in m
``x_um * M_PER_UM``. Every module converts through these names, never through a bare 1e-6.
"""
from __future__ import annotations

import math

# --- unit conversions -------------------------------------------------------------------------
M_PER_UM = 1e-6                 # metres in one micrometre
UM_PER_M = 1e6                  # micrometres in one metre
UM2_PER_M2 = 1e12               # square micrometres in one square metre
PA_PER_KPA = 1000.0             # pascals in one kilopascal
MS_PER_S = 1e3                  # milliseconds in one second
ZERO_CELSIUS_K = 273.15         # 0 degrees Celsius in kelvin


def celsius_to_kelvin(temperature_c: float) -> float:
    """T (K) = t (degrees C) + 273.15."""
    return temperature_c + ZERO_CELSIUS_K


# --- physical constants and the paper's material values ----------------------------------------
K_BOLTZMANN_J_PER_K = 1.380649e-23
TEMPERATURE_K = celsius_to_kelvin(22.0)     # the paper's 22 C (295.15 K)
KT_J = K_BOLTZMANN_J_PER_K * TEMPERATURE_K  # thermal energy, J
KAPPA_J = 22.3 * KT_J                       # bending modulus, J  (~9.1e-20 J)
MU_OUT_PA_S = 0.030                         # suspending-medium viscosity, Pa s
PSI_PA = 6894.757293168                     # one psi in pascals


def bending_time_s(radius_m: float, mu_pa_s: float = MU_OUT_PA_S, kappa_j: float = KAPPA_J) -> float:
    """Bending time scale mu a^3 / kappa in seconds (a = 10 um gives ~330 s)."""
    return mu_pa_s * radius_m ** 3 / kappa_j


def capillary_number(eps0_per_s: float, radius_m: float, mu_pa_s: float = MU_OUT_PA_S,
                     kappa_j: float = KAPPA_J) -> float:
    """Ca = mu eps0 a^3 / kappa (dimensionless)."""
    return eps0_per_s * bending_time_s(radius_m, mu_pa_s, kappa_j)


def deborah_number(period_s: float, radius_m: float, mu_pa_s: float = MU_OUT_PA_S,
                   kappa_j: float = KAPPA_J) -> float:
    """De = mu a^3 / (kappa T) (dimensionless)."""
    return bending_time_s(radius_m, mu_pa_s, kappa_j) / period_s


def stokes_einstein_diffusivity(radius_m: float, mu_pa_s: float = MU_OUT_PA_S,
                                kt_j: float = KT_J) -> float:
    """Translational diffusivity D = k_B T / (6 pi mu a) in m^2/s."""
    return kt_j / (6.0 * math.pi * mu_pa_s * radius_m)
