"""Superelevation design table: AASHTO Green Book "method 5" distribution of e and f.

AASHTO, A Policy on Geometric Design of Highways and Streets (the "Green Book"), 7th ed. 2018,
sec. 3.3.5-3.3.6 (metric): the side friction f and the superelevation rate e share the lateral
demand e + f = V^2 / (127 R) (V in km/h, R in m; eq. 3-8) as follows. With curvature D = 1/R,
running speed V_R (the Green Book's average running speed for low-volume conditions,
RUNNING_SPEED_KPH below) and design speed V_d, the rate e_max is reached at
D_PI = 127 e_max / V_R^2 by a vehicle at V_R with no friction; f follows an asymmetric
parabola in D through 0, (D_PI, h_PI) and (D_max, f_max):

    h_PI = e_max (V_d^2 / V_R^2 - 1),   D_max = 127 (e_max + f_max) / V_d^2
    S1 = h_PI / D_PI,   S2 = (f_max - h_PI) / (D_max - D_PI)
    M_O = D_PI (D_max - D_PI) (S2 - S1) / (2 D_max)
    f(D) = M_O (D / D_PI)^2 + S1 D                                       for D <= D_PI
    f(D) = M_O ((D_max - D) / (D_max - D_PI))^2 + h_PI + S2 (D - D_PI)   for D >  D_PI
    e(D) = V_d^2 D / 127 - f(D)

f_max per design speed is Green Book Table 3-7 (metric); these reproduce its minimum radii,
R_min = V^2 / (127 (e_max + f_max)). The rate is zero on a straight and capped at e_max
below R_min (a curve that tight is below the design minimum for that speed). This is map
knowledge (pure numpy), so estimators and controllers may import it (thesis eq. 3.43 blends it
with the estimated bank over the lane keeper's horizon).
"""

from __future__ import annotations

import functools
import math

import numpy as np

# Green Book 2018 Table 3-7 (metric): design speed km/h -> maximum side friction f_max.
SIDE_FRICTION_MAX = {
    20: 0.35,
    30: 0.28,
    40: 0.23,
    50: 0.19,
    60: 0.17,
    70: 0.15,
    80: 0.14,
    90: 0.13,
    100: 0.12,
    110: 0.11,
    120: 0.09,
    130: 0.08,
}
# Green Book 2018 (metric) average running speed km/h used by method 5 for each design speed.
RUNNING_SPEED_KPH = {
    20: 20,
    30: 30,
    40: 40,
    50: 47,
    60: 55,
    70: 63,
    80: 70,
    90: 77,
    100: 85,
    110: 91,
    120: 98,
    130: 102,
}


def _interp_table(table: dict[int, float], speed_kph: float) -> float:
    speeds = np.array(sorted(table))
    if not speeds[0] <= speed_kph <= speeds[-1]:
        raise ValueError(
            f"design speed must be {speeds[0]}..{speeds[-1]} km/h for the AASHTO table, "
            f"got {speed_kph:.1f} km/h"
        )
    return float(np.interp(speed_kph, speeds, [table[int(v)] for v in speeds]))


def minimum_radius_m(design_speed_mps: float, e_max: float = 0.08) -> float:
    """Green Book minimum radius R_min = V^2 / (127 (e_max + f_max)) (eq. 3-10, metric)."""
    v_kph = design_speed_mps * 3.6
    f_max = _interp_table(SIDE_FRICTION_MAX, v_kph)
    return v_kph**2 / (127.0 * (e_max + f_max))


@functools.lru_cache(maxsize=64)
def _method5_constants(design_speed_mps: float, e_max: float) -> tuple[float, ...]:
    """The speed-dependent constants of method 5 (v_kph, 1/R_PI, 1/R_min, h_PI, S1, S2, M_O):
    a lane keeper previews one design speed for a whole horizon, so they are computed once."""
    if not 0.0 < e_max <= 0.12:
        raise ValueError(f"e_max must be a rate in (0, 0.12] (for example 0.08), got {e_max}")
    v_kph = design_speed_mps * 3.6
    f_max = _interp_table(SIDE_FRICTION_MAX, v_kph)
    v_run = _interp_table(RUNNING_SPEED_KPH, v_kph)
    d_pi = 127.0 * e_max / v_run**2
    d_max = 127.0 * (e_max + f_max) / v_kph**2
    h_pi = e_max * (v_kph**2 / v_run**2 - 1.0)
    s1 = h_pi / d_pi
    s2 = (f_max - h_pi) / (d_max - d_pi)
    m_o = d_pi * (d_max - d_pi) * (s2 - s1) / (2.0 * d_max)
    return v_kph, d_pi, d_max, h_pi, s1, s2, m_o


def design_superelevation_rate(
    radius_m: float, design_speed_mps: float, e_max: float = 0.08
) -> float:
    """Design superelevation rate e (m/m, unsigned) for a curve of radius R (method 5)."""
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ValueError(f"radius_m must be a positive finite number of metres, got {radius_m}")
    return _method5_rate(
        1.0 / radius_m, _method5_constants(float(design_speed_mps), float(e_max)), e_max
    )


def _method5_rate(d: float, constants: tuple[float, ...], e_max: float) -> float:
    """Method 5's e at curvature d = 1/R from `_method5_constants`."""
    v_kph, d_pi, d_max, h_pi, s1, s2, m_o = constants
    if d >= d_max:
        return e_max
    if d <= d_pi:
        f = m_o * (d / d_pi) ** 2 + s1 * d
    else:
        f = m_o * ((d_max - d) / (d_max - d_pi)) ** 2 + h_pi + s2 * (d - d_pi)
    return float(min(max(v_kph**2 * d / 127.0 - f, 0.0), e_max))


def design_bank_rad(curvature_1pm, design_speed_mps: float, e_max: float = 0.08) -> np.ndarray:
    """Signed design bank angle for curvature kappa (positive left): bank = -sign(kappa) atan(e).

    A left curve (kappa > 0) raises its outer, right edge, so its bank is negative in the
    ISO / OpenDRIVE sign (docs/conventions.md). Straight (kappa = 0) gives 0.
    """
    k = np.asarray(curvature_1pm, dtype=float)
    out = [0.0] * k.size
    constants = None  # looked up (and e_max checked) at the first curved point
    for i, kk in enumerate(k.ravel().tolist()):  # plain floats: a lane keeper's 40-point horizon
        if kk != 0.0:
            radius = 1.0 / abs(kk)
            if not (math.isfinite(radius) and radius > 0):
                raise ValueError(
                    f"radius_m must be a positive finite number of metres, got {radius}"
                )
            if constants is None:
                constants = _method5_constants(float(design_speed_mps), float(e_max))
            e = _method5_rate(1.0 / radius, constants, e_max)
            out[i] = -math.copysign(math.atan(e), kk)
    return np.array(out).reshape(k.shape)
