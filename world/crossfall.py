"""OpenDRIVE crossfall as real surface geometry: the cross-section falls from the reference line.

ASAM OpenDRIVE 1.4 sec. 5.3.6.2 (`lateralProfile/crossfall`, side left/right/both): the angle
cf(s) (cubic in s, radians) by which the road surface falls from the reference line towards the
outer edge of that side. As in libOpenDRIVE's surface construction the height is added along
the reference frame's normal e_h (the third axis of R_z(heading) R_y(-grade) R_x(bank)):

    P(s, t) = r(s) + t e_t(s) + h(s, t) e_h(s),   h = -|t| tan cf_side(s)

so dh/dt = -sign(t) tan cf (a crease along t = 0 where both sides fall: a crown) and
dh/ds = -|t| cf' / cos^2 cf. The local bank the tyres feel is phi - sign(t) cf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.world.profiles import CubicProfile


@dataclass(frozen=True)
class Crossfall:
    """Crossfall angle per side (left: t > 0, right: t < 0), radians, cubic in s."""

    left: CubicProfile
    right: CubicProfile

    @property
    def is_zero(self) -> bool:
        return self.left.is_zero and self.right.is_zero

    def height(self, s, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h, dh/ds, dh/dt) at (s, t) (arrays, broadcast)."""
        s, t = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(t, dtype=float))
        left = t > 0.0
        cf = np.where(left, self.left.evaluate(s), self.right.evaluate(s))
        dcf = np.where(left, self.left.evaluate(s, 1), self.right.evaluate(s, 1))
        tan = np.tan(cf)
        return -np.abs(t) * tan, -np.abs(t) * dcf / np.cos(cf) ** 2, -np.sign(t) * tan

    def bank_offset(self, s: float, t: float) -> float:
        """The crossfall's share of the local bank at (s, t): -sign(t) cf (scalar)."""
        if t == 0.0:
            return 0.0
        cf, _ = (self.left if t > 0 else self.right).value_and_slope(s)
        return -math.copysign(cf, t)

    def rate(self, s: np.ndarray) -> float:
        """max |cf'| over stations s (the twist a mesh has to follow)."""
        return float(
            np.max(np.abs(np.concatenate([self.left.evaluate(s, 1), self.right.evaluate(s, 1)])))
        )

    @property
    def s_m(self) -> np.ndarray:
        return np.union1d(self.left.s_m, self.right.s_m)


def frame_normal_and_rate(heading, grade, bank, k, dg, dphi):
    """e_h (the reference frame's normal) and de_h/ds (chain rule in heading, grade, bank)."""
    ch, sh = np.cos(heading), np.sin(heading)
    cg, sg = np.cos(grade), np.sin(grade)
    cb, sb = np.cos(bank), np.sin(bank)
    e_h = np.stack([sh * sb - sg * cb * ch, -sg * cb * sh - ch * sb, cg * cb], axis=-1)
    d_h = np.stack([ch * sb + sg * cb * sh, -sg * cb * ch + sh * sb, 0.0 * ch], axis=-1)
    d_g = np.stack([-cg * cb * ch, -cg * cb * sh, -sg * cb], axis=-1)
    d_b = np.stack([sh * cb + sg * sb * ch, sg * sb * sh - ch * cb, -cg * sb], axis=-1)
    rate = k[..., None] * d_h + dg[..., None] * d_g + dphi[..., None] * d_b
    return e_h, rate
