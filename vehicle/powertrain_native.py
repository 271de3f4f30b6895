"""The per-physics-step powertrain (`Powertrain.step` + `Transmission.select`) compiled to C.

Why: at the 2 ms step the Python powertrain cost about 6 us per step, plus about 6 us of
per-step Python glue in the plant, against a 28 us bare `mj_step` (profiled with perf_counter
around each piece, `benchmarks/bench_plant.py` scenario). `vehicle.plant_native` runs whole
physics steps in C and calls `pt_step` (C text in `vehicle.powertrain_native_c`); this
module holds the ctypes mirrors of its parameter and state structs and the state transfer
to and from the Python `Powertrain`, which stays the reference (and the fallback with
`MJDRIVE_NO_NATIVE=1`).

The C code is the Python arithmetic line by line in the same operation order (thesis eq.
2.14-2.16 drive side; converter, lock-up clutch, idle governor, torque lag and shift
inertia phase as documented in `vehicle.powertrain`/`vehicle.transmission`/
`vehicle.torque_converter`), built without FMA contraction, so both paths agree to the last
bit in practice; `tests/test_powertrain_native.py` checks them over mixed driving. Every
parameter comes from `VehicleParams`/`EngineMap` and the Python modules' constants at bind
time; nothing is hard-coded here. The fuel rate (`ScalarEngine.fuel_rate_gps`, bilinear
BSFC) is compiled too; the brake torques stay in Python (once per `Plant.step`).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mjdrive.models.engine_map import _SOURCE_MAX_SPEED_RADPS, IDLE_FUEL_RATE_GPS
from mjdrive.vehicle import powertrain as ptm
from mjdrive.vehicle import torque_converter as tcm
from mjdrive.vehicle import transmission as tm
from mjdrive.vehicle.engine import _CT_BASE_NM
from mjdrive.vehicle.powertrain import Powertrain
from mjdrive.vehicle.powertrain_native_c import SOURCE

MAX_GEARS = 15  # MAXG - 1 in the C text

__all__ = ["SOURCE", "PtOut", "PtParams", "PtState", "build_params", "load_state", "store_state"]


_ARRAY = ctypes.c_double * (MAX_GEARS + 1)
_PARAM_DOUBLES = (
    "final_drive",
    "min_w",
    "max_w",
    "rpm_per_radps",
    "max_sched_rpm",
    "shift_dwell",
    "shift_time",
    "knee",
    "kickdown_knee",
    "gain",
    "demand_filter",
    "k_mot",
    "src_max",
    "w_idle",
    "w_max",
    "inv_k2",
    "inv_k2c",
    "csr",
    "stall_tr",
    "overrun",
    "j_e",
    "lock_on",
    "lock_off",
    "lag",
    "gov_gain",
    "j_t",
    "t_drag",
    "lock_delay",
    "lock_capacity",
    "lock_ramp",
    "lock_release",
    "lock_release_bar",
)


class PtParams(ctypes.Structure):
    """Mirror of the C `PtParams`."""

    _fields_ = (
        [(name, _ARRAY) for name in ("ratios", "eff", "up", "down")]
        + [(name, ctypes.c_void_p) for name in ("wot_w", "wot_t", "grid_w", "grid_t", "bsfc")]
        + [(name, ctypes.c_double) for name in ("idle_fuel", *_PARAM_DOUBLES)]
        + [(name, ctypes.c_int) for name in ("top", "n_wot", "n_gw", "n_gt")]
    )


# C state field -> (owner, Python attribute): "pt" = Powertrain, "box" = its Transmission
STATE_MAP = (
    ("tss", "box", "time_since_shift_s"),
    ("ratio_from", "box", "_ratio_from"),
    ("box_demand", "box", "_demand"),
    ("lock_cap", "pt", "_lock_cap"),
    ("release_rate", "pt", "_release_rate"),
    ("w_e", "pt", "_w_e"),
    ("w_t_free", "pt", "_w_t_free"),
    ("w_t_prev", "pt", "_w_t_prev"),
    ("combustion", "pt", "_combustion"),
    ("t_eng", "pt", "_t_eng"),
    ("demand", "pt", "_demand"),
    ("gear", "box", "gear"),
    ("locked", "pt", "_locked"),
    ("lock_wanted", "pt", "_lock_wanted"),
)
_BOOL_FIELDS = {"locked", "lock_wanted"}


class PtState(ctypes.Structure):
    """Mirror of the C `PtState` (the Powertrain and Transmission state of `STATE_MAP`)."""

    _fields_ = [(name, ctypes.c_double) for name, _, _ in STATE_MAP[:11]] + [
        (name, ctypes.c_int) for name in ("gear", "locked", "lock_wanted", "pad")
    ]


class PtOut(ctypes.Structure):
    """Mirror of the C `PtOut`: one step's drive torque, speeds, torque, inertia and fuel."""

    _fields_ = [
        (name, ctypes.c_double) for name in ("drive", "w_e", "w_t", "t_eng", "j_refl", "fuel")
    ] + [
        ("gear", ctypes.c_int),
        ("locked", ctypes.c_int),
    ]


def build_params(powertrain: Powertrain) -> tuple[PtParams, tuple]:
    """The C parameter struct for a `Powertrain` (its params, engine map and the module
    constants), and the arrays it points into (keep them alive with the struct)."""
    box, eng, conv = powertrain._gearbox, powertrain._engine, powertrain._converter
    top = box.top_gear
    if top > MAX_GEARS:
        raise ValueError(
            f"powertrain.gear_ratios: the compiled powertrain takes at most {MAX_GEARS} gears, "
            f"got {top}"
        )
    wot_w = np.ascontiguousarray(eng._wot_w, dtype=np.float64)
    wot_t = np.ascontiguousarray(eng._wot_t, dtype=np.float64)
    grid_w = np.ascontiguousarray(eng._grid_w, dtype=np.float64)
    grid_t = np.ascontiguousarray(eng._grid_t, dtype=np.float64)
    bsfc = np.ascontiguousarray(eng._bsfc, dtype=np.float64)
    if bsfc.shape != (len(grid_w), len(grid_t)) or min(bsfc.shape) < 2:
        raise ValueError(
            f"engine map: bsfc grid must be (speeds, torques) >= 2 x 2, got {bsfc.shape}"
        )
    p = PtParams(
        ratios=_ARRAY(*box.ratios),
        eff=_ARRAY(*box.efficiency),
        up=_ARRAY(*box._up),
        down=_ARRAY(*box._down),
        wot_w=wot_w.ctypes.data,
        wot_t=wot_t.ctypes.data,
        grid_w=grid_w.ctypes.data,
        grid_t=grid_t.ctypes.data,
        bsfc=bsfc.ctypes.data,
        idle_fuel=IDLE_FUEL_RATE_GPS,
        final_drive=box.final_drive,
        min_w=box._min_w,
        max_w=box._max_w,
        rpm_per_radps=tm.RPM_PER_RADPS,
        max_sched_rpm=tm.MAX_SCHEDULED_RPM,
        shift_dwell=tm.SHIFT_DWELL_S,
        shift_time=tm.SHIFT_TIME_S,
        knee=tm.SHIFT_DEMAND_KNEE,
        kickdown_knee=tm.KICKDOWN_DEMAND_KNEE,
        gain=tm.SHIFT_DEMAND_GAIN,
        demand_filter=tm.SHIFT_DEMAND_FILTER_S,
        k_mot=eng._scale * _CT_BASE_NM,
        src_max=_SOURCE_MAX_SPEED_RADPS,
        w_idle=powertrain._w_idle,
        w_max=powertrain._w_max,
        inv_k2=conv._inv_k2,
        inv_k2c=conv._inv_k2_coupling,
        csr=tcm.COUPLING_SPEED_RATIO,
        stall_tr=tcm.STALL_TORQUE_RATIO,
        overrun=tcm.OVERRUN_CAPACITY_RATIO,
        j_e=powertrain._j_e,
        lock_on=powertrain._lock_on,
        lock_off=powertrain._lock_off,
        lag=ptm.ENGINE_TORQUE_LAG_S,
        gov_gain=ptm.IDLE_GOVERNOR_GAIN,
        j_t=ptm.TURBINE_INERTIA_KGM2,
        t_drag=ptm.TURBINE_DRAG_NMSPRAD,
        lock_delay=ptm.LOCKUP_DELAY_AFTER_SHIFT_S,
        lock_capacity=ptm.LOCKUP_CAPACITY_NM,
        lock_ramp=ptm.LOCKUP_RAMP_NMPS,
        lock_release=ptm.LOCKUP_RELEASE_S,
        lock_release_bar=ptm.LOCKUP_RELEASE_BRAKE_BAR,
        top=top,
        n_wot=len(wot_w),
        n_gw=len(grid_w),
        n_gt=len(grid_t),
    )
    return p, (wot_w, wot_t, grid_w, grid_t, bsfc)


def load_state(state: PtState, powertrain: Powertrain) -> None:
    """Copy the Python powertrain's state into the C struct."""
    box = powertrain._gearbox
    for field, owner, attr in STATE_MAP:
        value = getattr(box if owner == "box" else powertrain, attr)
        setattr(state, field, int(value) if field in _BOOL_FIELDS else value)


def store_state(state: PtState, powertrain: Powertrain) -> None:
    """Copy the C struct's state back into the Python powertrain."""
    box = powertrain._gearbox
    for field, owner, attr in STATE_MAP:
        value = getattr(state, field)
        setattr(
            box if owner == "box" else powertrain,
            attr,
            bool(value) if field in _BOOL_FIELDS else value,
        )
