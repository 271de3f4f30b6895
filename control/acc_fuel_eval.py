"""The plant-consistent fuel model evaluated on many points in one call (issue 19 solve time).

`PlantFuelModel.casadi_rate` is a CasADi SX function of one point; the economic NMPC needs it,
with its gradient and Hessian, at every step of the horizon for every gear candidate, and the
rate alone to price each candidate's plan. Called from Python, a CasADi function converts each
numpy argument to a DM (about 0.2 us per value) and each result back; for 30-90 points that
cost as much as the evaluation itself. Here each point count gets its mapped function
(`Function.map`, built on first use and kept) and a `casadi.FunctionBuffer` that reads and
writes preallocated numpy arrays in place, so one call is one evaluation of the SX code.

The SX code is compiled: CasADi generates its C (`CodeGenerator`), `vehicle.native_build`
builds it into the kernel cache (keyed by the source, so by the fuel model's constants) and
`casadi.external` loads it. The same operations in the same order, without the SX virtual
machine: identical results (`tests/test_acc_fuel_eval.py`), 576 -> 68 us for the 93 points
of a three-gear linearisation. Without a compiler, or with `MJDRIVE_NO_NATIVE=1`, the SX
function runs as before, announced once on stderr (`compute_path` says which).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.vehicle.native_build import announce_fallback, library_path

N_INPUTS = 6  # v, a, ratio, eta, m_eff, locked (the arguments of `casadi_rate`)
STEM = "acc_fuel"


def compiled(fn: ca.Function, stem: str) -> ca.Function | None:
    """`fn` generated as C, built into the kernel cache and loaded; None if unavailable."""
    generator = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
    generator.add(fn)
    path = library_path(source=generator.dump(), stem=stem)
    return None if path is None else ca.external(fn.name(), str(path))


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
        names = {True: f"{STEM}_hess", False: f"{STEM}_rate"}
        built = {d: compiled(fn, names[d]) for d, fn in self._fns.items()}
        self.compute_path = "compiled" if all(f is not None for f in built.values()) else "python"
        if self.compute_path == "compiled":
            self._fns = built
        else:
            announce_fallback("the economic ACC's fuel model", f"{STEM}_hess")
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
