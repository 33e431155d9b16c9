"""Constitutive laws: wear-flat friction, Herschel-Bulkley mud, bit-rock interaction.

Scalar functions in numba's subset, used by the linearisation (called from Python) and by
the compiled nonlinear right-hand side alike, so both models share one law.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import njit

__all__ = ["friction_coefficient", "friction_slope", "hb_stress", "hb_slope", "signed_power"]


@njit
def friction_coefficient(speed, mu_static, mu_kinetic, c1, c2):
    """mu(w) = (2/pi) atan(c1 w) [mu_k + (mu_s - mu_k)/(1 + c2 |w|)].

    Eq. (7) in the consistent form of MODEL_NOTES (erratum: the paper's Eq. 7 misses the
    mu_k term): odd in w, -> mu_s as w -> 0+, -> mu_k at high speed.
    """
    return (2.0 / math.pi) * math.atan(c1 * speed) * (
        mu_kinetic + (mu_static - mu_kinetic) / (1.0 + c2 * abs(speed)))


@njit
def friction_slope(speed, mu_static, mu_kinetic, c1, c2):
    """d mu / d w of :func:`friction_coefficient` (used in A46's d mu/d omega)."""
    weakening = mu_kinetic + (mu_static - mu_kinetic) / (1.0 + c2 * abs(speed))
    sgn = 1.0 if speed > 0 else (-1.0 if speed < 0 else 0.0)
    d_weak = -(mu_static - mu_kinetic) * c2 * sgn / (1.0 + c2 * abs(speed)) ** 2
    return (2.0 / math.pi) * (c1 / (1.0 + (c1 * speed) ** 2) * weakening
                              + math.atan(c1 * speed) * d_weak)


@njit
def signed_power(value, exponent):
    """Odd extension sign(v) |v|^n of a power law (MODEL_NOTES errata); 0^0 = 0."""
    if value == 0.0:
        return 0.0
    if exponent == 0.5:      # the default mud: sqrt is several times cheaper than pow
        mag = math.sqrt(abs(value))
    elif exponent == 1.0:
        mag = abs(value)
    else:
        mag = abs(value) ** exponent
    return mag if value > 0 else -mag


@njit
def hb_stress(rate, tau_y, k_f, n_f, rate_reg):
    """Herschel-Bulkley wall shear stress of a signed shear rate (Eq. 8, odd extension).

    tau = sign(g) [tau_y + k_f |g|^n_f] for |g| >= rate_reg; below it the secant through
    zero, tau(rate_reg) * g / rate_reg (regularisation of the yield-stress jump and of the
    infinite slope at zero for n_f < 1; MODEL_NOTES).
    """
    if abs(rate) >= rate_reg:
        return signed_power(rate, n_f) * k_f + (tau_y if rate > 0 else -tau_y)
    edge = tau_y + k_f * rate_reg ** n_f
    return edge * rate / rate_reg


@njit
def hb_slope(rate, tau_y, k_f, n_f, rate_reg):
    """d tau / d rate of :func:`hb_stress` (k_f n_f |g|^(n_f - 1) above rate_reg)."""
    if abs(rate) >= rate_reg:
        if n_f == 0.0:
            return 0.0
        return k_f * n_f * abs(rate) ** (n_f - 1.0)
    return (tau_y + k_f * rate_reg ** n_f) / rate_reg


@njit
def hb_stress_array(rates, tau_y, k_f, n_f, rate_reg):
    """:func:`hb_stress` over an array of shear rates (the same law, compiled loop)."""
    out = np.empty(rates.shape[0])
    for i in range(rates.shape[0]):
        out[i] = hb_stress(rates[i], tau_y, k_f, n_f, rate_reg)
    return out


@njit
def hb_slope_array(rates, tau_y, k_f, n_f, rate_reg):
    """:func:`hb_slope` over an array of shear rates."""
    out = np.empty(rates.shape[0])
    for i in range(rates.shape[0]):
        out[i] = hb_slope(rates[i], tau_y, k_f, n_f, rate_reg)
    return out
