"""The plant-consistent fuel model evaluated on many points in one call (issue 19 solve time).

`PlantFuelModel.casadi_rate` is a CasADi SX function of one point; the economic NMPC needs it,
with its gradient and Hessian, at every step of the horizon for every gear candidate, and the
rate alone to price each candidate's plan. Called from Python, a CasADi function converts each
numpy argument to a DM (about 0.2 us per value) and each result back; for 30-90 points that
cost as much as the evaluation itself. Here each point count gets its mapped function
(`Function.map`, built on first use and kept) and a `casadi.FunctionBuffer` that reads and
writes preallocated numpy arrays in place, so one call is one evaluation of the SX code.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mjdrive.control.fuel_model_plant import PlantFuelModel

N_INPUTS = 6  # v, a, ratio, eta, m_eff, locked (the arguments of `casadi_rate`)


class _Mapped:
    """One mapped function over `m` points with its buffer and in-place arrays."""

    def __init__(self, fn: ca.Function, m: int, derivatives: bool):
        self.buffer, self.trigger = fn.map(m).buffer()
        self.points = np.zeros((N_INPUTS, m))
        widths = (1, 2, 3) if derivatives else (1,)  # rate; d/d(v, a); Hessian vv, va, aa
        self.outputs = [np.zeros((m, w)) for w in widths]  # CasADi column-major = row per point
        for i in range(N_INPUTS):
            self.buffer.set_arg(i, memoryview(self.points[i]))
        for i, out in enumerate(self.outputs):
            self.buffer.set_res(i, memoryview(out.reshape(-1)))


class BatchedFuel:
    """`evaluate(points)`: the fuel rate (and, with `derivatives`, its gradient and Hessian in
    (v, a)) at the columns of a (6, M) array of (v, a, ratio, eta, m_eff, locked)."""

    def __init__(self, fuel_model: PlantFuelModel):
        self._fns = {
            True: fuel_model.casadi_rate(),
            False: fuel_model.casadi_rate(derivatives=False),
        }
        self._mapped: dict[tuple[bool, int], _Mapped] = {}

    def evaluate(self, points: np.ndarray, *, derivatives: bool) -> list[np.ndarray]:
        """Copies of rate (M,), and with `derivatives` grad (M, 2) and Hessian (M, 3)."""
        if points.ndim != 2 or points.shape[0] != N_INPUTS:
            raise ValueError(f"points must be ({N_INPUTS}, M), got {points.shape}")
        key = (derivatives, points.shape[1])
        mapped = self._mapped.get(key)
        if mapped is None:
            mapped = self._mapped[key] = _Mapped(self._fns[derivatives], key[1], derivatives)
        mapped.points[:] = points
        mapped.trigger()
        rate, *rest = (out.copy() for out in mapped.outputs)
        return [rate[:, 0], *rest]
