"""The dual UKF's filter step compiled: one ctypes call per filter and step (issue 15).

`VectorisedUkf.step` (predict, then update with the innovation gate, then the roll-rate gyro's
linear update when given, `roll_gyro`) costs about 200 numpy calls of 0.5-1 us on arrays of
9-13 rows; `NativeUkf.step` runs the same arithmetic in C
(`ukf_native_c.SOURCE` with the models of `road_models_c.SOURCE`), built and cached by
`vehicle.native_build` (the plant's builder: system compiler, per-user cache, IEEE flags) and
called with one pointer to a struct of preallocated buffers. The state, covariance and gate
history stay where the Python filter keeps them (`x`, `P`, `InnovationGate.history`): they are
copied into the buffers before the call and out after it, so the Python step
(`VectorisedUkf.predict` + `update`) is the reference, the fallback with `MJDRIVE_NO_NATIVE=1`
or without a compiler (announced once on stderr; `DualUkf.compute_path` says which ran,
`estimator_compiled` in the run's `metrics.json`), and the step taken when a covariance needs
the eigenvalue repair (`ukf_linalg._repair`), from the same state. tests/test_ukf_native.py
holds the two together on random steps, gaps, gate rejections and inflations.
"""

from __future__ import annotations

import ctypes
import dataclasses
import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjdrive.estimation.innovation_gate import InnovationGate
from mjdrive.estimation.road_models import LateralInputs, LongitudinalInputs, ModelConstants
from mjdrive.estimation.road_models_c import SOURCE as MODELS_SOURCE
from mjdrive.estimation.roll_gyro import BANK_RATE, ROLL_RATE
from mjdrive.estimation.ukf import UpdateResult, VectorisedUkf, _no_update
from mjdrive.estimation.ukf_native_c import SOURCE as CORE_SOURCE
from mjdrive.vehicle.native_build import load_library, native_disabled

LOG = logging.getLogger(__name__)
STEM = "ukf_kernel"
MODELS = {"long": 0, "lat": 1, "lumped": 2}
CONSTANT_FIELDS = tuple(f.name for f in dataclasses.fields(ModelConstants))
_P = ctypes.c_void_p


class UkfArgs(ctypes.Structure):
    """Mirror of the C `UkfArgs` (checked against `ukf_args_size` at load)."""

    _fields_ = [
        *((name, ctypes.c_int) for name in ("n", "m", "model", "has_gate", "drift_steps")),
        *(
            (name, ctypes.c_double)
            for name in ("spread", "dt", "scale", "gate_sigma", "target_var", "max_inflation")
        ),
        *((name, _P) for name in ("inputs", "wm", "wc", "Q", "R", "c", "x", "P", "z")),
        *((name, _P) for name in ("gate_prev", "gate_faulted", "gate_run", "nu", "nu_std")),
        ("nis", ctypes.c_double),
        *(
            (name, ctypes.c_int)
            for name in ("used", "gated", "dof", "updated", "inflated", "finite")
        ),
        ("sum_z", ctypes.c_double),
        ("sum_r_std", ctypes.c_double),
        ("sum_i", ctypes.c_int),
        ("sum_j", ctypes.c_int),
    ]


_library: list[Any] = []  # [lib or None] once built or refused


def load_kernel() -> Any | None:
    """The compiled library (built into the kernel cache on first use), or None (the reason:
    `vehicle.native_build.failure_reason(STEM)`)."""
    if native_disabled():  # asked at every call: a test may set it after a first build
        return load_library(source=MODELS_SOURCE + CORE_SOURCE, stem=STEM)
    if not _library:
        lib = load_library(source=MODELS_SOURCE + CORE_SOURCE, stem=STEM)
        if lib is not None:
            lib.ukf_step.argtypes = [_P]
            lib.ukf_step.restype = ctypes.c_int
            if lib.ukf_args_size() != ctypes.sizeof(UkfArgs):
                raise RuntimeError("ukf_native: UkfArgs does not match the C struct")
        _library.append(lib)
    return _library[0]


def _inputs(is_long: bool, inputs: Any) -> list[float]:
    if is_long:
        i: LongitudinalInputs = inputs
        return [i.accel_increment_mps2, i.yaw_rate_times_vy, i.rotating_mass_ratio, 0.0]
    j: LateralInputs = inputs
    return [j.road_wheel_angle_rad, j.vx_mps, j.grade_rad, j.grade_rate_radps]


class NativeUkf(VectorisedUkf):
    """`VectorisedUkf` of one of the dual UKF's models (`model`: "long", "lat" or "lumped")
    whose `step` is the compiled one; `predict` and `update` remain the Python ones."""

    def __init__(self, *, model: str, constants: ModelConstants, lib: Any, **kwargs: Any):
        super().__init__(**kwargs)
        n, m = self.x.size, len(self.measurement_names)
        if model not in MODELS or n > 6 or m > 3:
            raise ValueError(f"NativeUkf: model {model!r} with {n} states, {m} measurements")
        self.model = model
        self._is_long, self._m = model == "long", m
        self._step = lib.ukf_step
        sizes = {"inputs": 4, "wm": 2 * n + 1, "wc": 2 * n + 1, "Q": n * n, "R": m * m}
        sizes |= {"c": len(CONSTANT_FIELDS), "x": n, "P": n * n, "z": m, "gate_prev": m}
        sizes |= {"gate_faulted": m, "gate_run": m, "nu": m, "nu_std": m}
        self._store = np.zeros(sum(sizes.values()))
        a = self._args = UkfArgs(n=n, m=m, model=MODELS[model], spread=self._spread)
        a.sum_z, a.sum_i, a.sum_j = math.nan, BANK_RATE, ROLL_RATE
        views, start = {}, 0
        for name, size in sizes.items():
            if name == "x":
                x_at = start
            views[name] = self._store[start : start + size]
            setattr(a, name, views[name].ctypes.data)
            start += size
        self._in, self._x, self._z = views["inputs"], views["x"], views["z"]
        self._Pbuf = views["P"].reshape(n, n)
        # x and P are adjacent: the step's result is copied out once, `x` and `P` views of it
        # (`_out`); while they are still those views, the next step copies the pair in at once
        self._n, self._xP = n, self._store[x_at : x_at + n + n * n]
        self._out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._nu, self._nu_std = views["nu"], views["nu_std"]
        self._hist = self._store[start - 5 * m : start - 2 * m]  # prev, faulted, run: adjacent
        views["wm"][:], views["wc"][:] = self.Wm, self.Wc
        views["Q"][:], views["R"][:] = self.Q.ravel(), self.R.ravel()
        views["c"][:] = [getattr(constants, f) for f in CONSTANT_FIELDS]
        self._ptr = ctypes.addressof(a)
        full = (1 << m) - 1
        names = self.measurement_names
        self._names = [tuple(x for i, x in enumerate(names) if k >> i & 1) for k in range(full + 1)]
        self._full = full  # bit i: measurement i (the C step's used / gated masks)
        self._gate: InnovationGate | None = None  # the gate whose settings `_args` holds
        # the gate, and its change count, whose history `_hist` holds (written by this step)
        self._hist_of: tuple[InnovationGate | None, int] = (None, -1)
        self._finite: tuple[np.ndarray, np.ndarray] | None = None  # (x, P) known finite

    def step(
        self,
        *,
        dt: float,
        inputs: Any,
        z: np.ndarray | Sequence[float] | None,
        noise_scale: float = 1.0,
        gate: InnovationGate | None = None,
        roll_rate: tuple[float, float] | None = None,
    ) -> UpdateResult:
        """`predict(dt, inputs, noise_scale)`, `update(z, inputs, gate)`, then the roll-rate
        gyro's update (`roll_rate` = (z, r_std), lateral model only), compiled."""
        a, m = self._args, self._m
        if roll_rate is None:
            a.sum_z = math.nan
        elif self.model != "lat":
            raise ValueError(f"NativeUkf: a roll-rate update needs model lat, not {self.model!r}")
        else:
            a.sum_z, a.sum_r_std = roll_rate
        if z is None:
            z = np.full(m, np.nan)
        elif len(z) != m:
            raise ValueError(f"measurement must have shape ({m},) {self.measurement_names}")
        a.dt, a.scale = dt, noise_scale
        self._in[:] = _inputs(self._is_long, inputs)
        self._z[:] = z
        out = self._out
        if out is not None and out[1] is self.x and out[2] is self.P:
            np.copyto(self._xP, out[0])  # both, edits in place included
        else:
            np.copyto(self._x, self.x)
            np.copyto(self._Pbuf, self.P)
        if gate is not self._gate:
            self._gate = gate
            a.has_gate = gate is not None
            if gate is not None:
                a.gate_sigma, a.drift_steps = gate.gate_sigma, gate.drift_steps
                a.target_var, a.max_inflation = gate.target_sigma**2, gate.max_inflation
        if gate is not None and (gate is not self._hist_of[0] or gate.changes != self._hist_of[1]):
            self._hist[:] = gate.history()  # else the buffer holds it: this step wrote it last
        status = self._step(self._ptr)
        if status == 1:  # a covariance to repair: the Python step, from the unchanged state
            return super().step(
                dt=dt, inputs=inputs, z=z, noise_scale=noise_scale, gate=gate, roll_rate=roll_rate
            )
        n = self._n
        xp = self._xP.copy()
        self.x, self.P = x, P = xp[:n], xp[n:].reshape(n, n)
        self._out = (xp, x, P)
        self._finite = (x, P) if a.finite else None
        self._sigmas = None
        if gate is not None:
            gate.set_history(self._hist.tolist())
            gate.inflations += a.inflated
            self._hist_of = (gate, gate.changes)
        gated = self._names[a.gated]
        if not a.updated:
            if status == 2:
                LOG.warning("UKF innovation covariance singular; update skipped")
            return _no_update(m, self.measurement_names, gated)
        nis, dof = a.nis, a.dof
        self._record_nis(nis, dof)
        skipped = self._names[self._full ^ a.used]
        return UpdateResult(self._nu.copy(), self._nu_std.copy(), skipped, nis, dof, gated)

    def _state_finite(self) -> bool:
        """Known from the compiled step while `x` and `P` are the arrays it produced."""
        known = self._finite
        if known is not None and known[0] is self.x and known[1] is self.P:
            return True
        return super()._state_finite()
