"""Whole physics steps in C: steering, `mj_step1`, tires, powertrain, force writes, `mj_step2`.

Why: issue 3 asks for the full plant at >= half the bare `mj_step` rate. Profiled on the
`mjdrive bench plant` drive (perf_counter around each piece, us per 2 ms physics step, quiet
machine, before this module): bare `mj_step` 28; `Plant._physics_step` 42 = MuJoCo 28 +
compiled tire kernel 0.7 + Python powertrain 6 + Python glue 6 (steering actuator, numpy
writes, friction-loss update, the every-5-steps tire update 2); the 100 Hz `sense` + `truth`
+ `step` wrapper another 27 per physics step (ideal signals 25, sensor noise model 25,
truth 56 us per call). Bench: plant 76-82 vs bare 25-28 (ratio 0.32-0.34).

Now one ctypes call runs all of a `Plant.step`'s physics steps (`plant_steps` below calls
MuJoCo's own `mj_step1`/`mj_step2` from the `libmujoco` the Python bindings load, on the same
`mjModel`/`mjData`; `mujoco.h` from the wheel gives the struct layout), and
`vehicle.readout_native` compiles the readers. After (same method): Python glue 1.8 per
physics step (a `step(n=5)` call 155 us vs 147 for 5 bare steps), ideal signals 4, truth 28
(road projection 14 and road frame 8 of it, in Python in `world`/`vehicle.truth`).
In the bench drive MuJoCo's own step costs 10-30 % more than in the bare loop (the Python
between ticks evicts its working set); results: see `benchmarks/bench_plant.py`.

Before each `mj_step1` the wheel contact planes are placed (`vehicle.wheel_contact_native`)
at the foot points of the wheel centres, which `vehicle.wheel_contact_centres` computes from
`qpos` (MuJoCo's body pass on the wheel paths only: the same `xpos` as a full `mj_kinematics`,
which runs instead when that binding is absent).

The every-few-steps tire update (`tire_slow`, `vehicle.tire_native`) runs inside
`plant_steps` too; if `Plant._native_slow` has been replaced (a hook, e.g. a test's spy),
`plant_steps` instead returns (negated step count) after each such step and the plant calls
it.
The step is `Plant._physics_step`'s numpy/Python path line for line: the
steering actuator (first-order lag tau_s, thesis §3.3.2.1, rate limit, Ackermann), the tire
kernel, `pt_step` (`vehicle.powertrain_native`), the driveline inertia as armature, half the
drive torque per front wheel, brakes + rolling resistance as friction loss. The Python
`Powertrain` is the reference; the C struct holds the state between calls (copied in after
a reset, back into Python only when `Plant.powertrain` is read: `NativeLoop.sync_powertrain`).
A MuJoCo fatal error inside the compiled loop cannot become a Python exception (warnings
behave as in Python); run with `MJDRIVE_NO_NATIVE=1` to debug.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import mujoco
import numpy as np

from mjdrive.vehicle import (
    plant_truth_native,
    sensor_native,
    tire_native,
    wheel_contact_centres,
    wheel_contact_native,
)
from mjdrive.vehicle import powertrain_native as pn
from mjdrive.vehicle.native_build import load_library, record_failure
from mjdrive.vehicle.readout_native import READ_SOURCE, NativeReader, ReadArgs, SenseArgs
from mjdrive.vehicle.wheel_contact_centres import CENTRES_SOURCE, WheelCentres, mju_addresses
from mjdrive.vehicle.wheel_contact_native import CONTACT_SOURCE

LOOP_SOURCE = r"""
#include <stddef.h>
#include <mujoco/mujoco.h>

/* tire_slow on the current contacts: reads ncon, contact and efc_force from mjData. */
void tire_slow_data(SlowArgs *a, const mjData *d) {
    a->contact = (const char *)d->contact;
    a->stride = (int)sizeof(mjContact);
    a->off_geom = (int)offsetof(mjContact, geom);
    a->off_frame = (int)offsetof(mjContact, frame);
    a->off_efc = (int)offsetof(mjContact, efc_address);
    tire_slow(a, d->ncon, d->efc_force);
}

typedef void (*mj_fn)(const void *, void *);
typedef struct {
    mj_fn step1, step2; const void *m; void *d;
    TireArgs *tire; const PtParams *pp; PtState *ps;
    double *ctrl; const double *qvel; double *qfrc; double *armature; double *frictionloss;
    const double *touch; double *load_n; SlowArgs *slow;
    ContactArgs *contact; mj_fn kinematics;  /* contact planes (NULL: none) */
    CentreArgs *centres;  /* the wheel centres in C (NULL: a full mj_kinematics instead) */
    double dt, steer_cmd, throttle, brake_bar;
    double max_angle, max_rate, lag_factor, wheelbase, track;
    double steer, steer_target, driveline_inertia, rr_torque, time;  /* time: d->time after */
    double brake[4], rr_split[4];
    PtOut out;
    int ctrl_l, ctrl_r, front_l, front_r, spin[4];
    int request, brake_dirty, steps, refresh, slow_due, slow_in_c;
} LoopArgs;

static void steering(LoopArgs *a) {
    double lim = a->max_angle;
    double target = a->steer_cmd > -lim ? a->steer_cmd : -lim;
    target = target < lim ? target : lim;
    if (target == a->steer_target && a->steer == target) return;
    double h = a->dt;
    double rate = (target - a->steer) * a->lag_factor / h;
    double r = a->max_rate;
    rate = rate > -r ? rate : -r;
    rate = rate < r ? rate : r;
    a->steer += rate * h;
    if (fabs(target - a->steer) < 1e-12) a->steer = target;
    a->steer_target = target;
    double tan_mean = tan(a->steer);
    double half = 0.5 * a->track, L = a->wheelbase;
    a->ctrl[a->ctrl_l] = atan2(L * tan_mean, L - half * tan_mean);
    a->ctrl[a->ctrl_r] = atan2(L * tan_mean, L + half * tan_mean);
}

/* Struct sizes, to check the ctypes mirrors at load time. */
int plant_struct_size(int which) {
    switch (which) {
        case 0: return (int)sizeof(LoopArgs);
        case 1: return (int)sizeof(PtParams);
        case 2: return (int)sizeof(PtState);
        case 3: return (int)sizeof(TireArgs);
        case 4: return (int)sizeof(SlowArgs);
        default: return -1;
    }
}

/* Up to n physics steps; returns the steps run, negated when it stopped after a step whose
   slow tire update is due (and left to the caller: slow_in_c 0). */
int plant_steps(LoopArgs *a, int n) {
    a->slow_due = 0;
    for (int k = 0; k < n; ++k) {
        steering(a);
        if (a->contact) {  /* the wheel contact planes at the current configuration */
            mjData *dd = (mjData *)a->d;
            const double *xpos = dd->xpos;
            if (a->centres) {
                wheel_centres(a->centres);
                xpos = a->centres->pos;
            } else {
                a->kinematics(a->m, a->d);
            }
            contact_place(a->contact, xpos, dd->mocap_pos, dd->mocap_quat);
        }
        a->step1(a->m, a->d);
        tire_step(a->tire);
        double vx = a->tire->speed[0];
        int l = a->front_l, r = a->front_r;
        double wheel = 0.5 * (a->qvel[l] + a->qvel[r]);
        pt_step(a->pp, a->ps, a->dt, a->throttle, a->brake_bar, a->request, wheel, vx, &a->out);
        if (a->out.j_refl != a->driveline_inertia) {
            a->driveline_inertia = a->out.j_refl;
            a->armature[l] = a->armature[r] = 0.5 * a->out.j_refl;
        }
        a->qfrc[l] = a->qfrc[r] = 0.5 * a->out.drive;
        a->steps += 1;
        int slow = a->steps % a->refresh == 0;
        if (slow || a->brake_dirty) {
            a->brake_dirty = 0;
            if (slow) {
                double sum = 0.0;
                for (int w = 0; w < 4; ++w) sum += a->touch[w];
                double per = a->rr_torque / (1.0 > sum ? 1.0 : sum);
                for (int w = 0; w < 4; ++w) a->rr_split[w] = a->touch[w] * per;
            }
            for (int w = 0; w < 4; ++w) a->frictionloss[a->spin[w]] = a->brake[w] + a->rr_split[w];
        }
        a->step2(a->m, a->d);
        if (slow) {
            for (int w = 0; w < 4; ++w) a->load_n[w] = a->touch[w];
            if (a->slow_in_c) {
                tire_slow_data(a->slow, (const mjData *)a->d);
            } else {
                a->slow_due = 1;
                a->time = ((const mjData *)a->d)->time;
                return -(k + 1);
            }
        }
    }
    a->time = ((const mjData *)a->d)->time;
    return n;
}
"""

_D4, _I4 = ctypes.c_double * 4, ctypes.c_int * 4


class LoopArgs(ctypes.Structure):
    """Mirror of the C `LoopArgs`."""

    _fields_ = (
        [
            (name, ctypes.c_void_p)
            for name in (
                "step1",
                "step2",
                "m",
                "d",
                "tire",
                "pp",
                "ps",
                "ctrl",
                "qvel",
                "qfrc",
                "armature",
                "frictionloss",
                "touch",
                "load_n",
                "slow",
                "contact",
                "kinematics",
                "centres",
            )
        ]
        + [
            (name, ctypes.c_double)
            for name in [
                "dt",
                "steer_cmd",
                "throttle",
                "brake_bar",
                "max_angle",
                "max_rate",
                "lag_factor",
                "wheelbase",
                "track",
                "steer",
                "steer_target",
                "driveline_inertia",
                "rr_torque",
                "time",
            ]
        ]
        + [("brake", _D4), ("rr_split", _D4), ("out", pn.PtOut)]
        + [(name, ctypes.c_int) for name in ("ctrl_l", "ctrl_r", "front_l", "front_r")]
        + [("spin", _I4)]
        + [
            (name, ctypes.c_int)
            for name in ("request", "brake_dirty", "steps", "refresh", "slow_due", "slow_in_c")
        ]
    )


def _mujoco_steps() -> tuple | None:
    """Addresses of `mj_step1`, `mj_step2`, `mju_quat2Mat` and `mj_kinematics` in the
    libmujoco the bindings loaded, and (fifth) those of the `mju_*` routines the wheel
    centres call (`wheel_contact_centres.mju_addresses`), or None."""
    libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not libs:
        return None
    try:
        lib = ctypes.CDLL(str(libs[-1]))
        lib.mj_versionString.restype = ctypes.c_char_p
        if lib.mj_versionString().decode() != mujoco.mj_versionString():
            return None
    except (OSError, AttributeError):
        return None
    return (
        ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
        ctypes.cast(lib.mj_step2, ctypes.c_void_p).value,
        ctypes.cast(lib.mju_quat2Mat, ctypes.c_void_p).value,
        ctypes.cast(lib.mj_kinematics, ctypes.c_void_p).value,
        mju_addresses(lib),
    )


def load_plant_library():
    """The library with the tire kernel, `pt_step` and `plant_steps`, or None."""
    source = (
        tire_native.SOURCE
        + pn.SOURCE
        + CONTACT_SOURCE
        + CENTRES_SOURCE
        + LOOP_SOURCE
        + sensor_native.SOURCE
        + READ_SOURCE
        + plant_truth_native.PROJECT_SOURCE
    )
    include = Path(mujoco.__file__).parent / "include"
    if not (include / "mujoco" / "mujoco.h").exists():
        record_failure("plant_kernel", f"MuJoCo's C headers are missing ({include})")
        return None
    lib = load_library(source=source, stem="plant_kernel", include_dirs=(str(include),))
    if lib is None:
        return None
    tire_native.declare(lib)
    wheel_contact_native.declare(lib)
    wheel_contact_centres.declare(lib)
    plant_truth_native.declare(lib, ReadArgs)
    lib.pt_step.restype = None
    lib.plant_steps.argtypes = [ctypes.POINTER(LoopArgs), ctypes.c_int]
    lib.plant_steps.restype = ctypes.c_int
    lib.tire_slow_data.argtypes = [ctypes.POINTER(tire_native.SlowArgs), ctypes.c_void_p]
    lib.tire_slow_data.restype = None
    lib.plant_struct_size.restype = ctypes.c_int
    lib.read_struct_size.restype = ctypes.c_int
    lib.sense_struct_size.restype = ctypes.c_int
    lib.bus_struct_size.restype = ctypes.c_int
    lib.plant_sense.argtypes = [ctypes.POINTER(SenseArgs)]
    lib.plant_sense.restype = None
    mirrors = (LoopArgs, pn.PtParams, pn.PtState, tire_native.TireArgs, tire_native.SlowArgs)
    sizes = [lib.plant_struct_size(k) for k in range(len(mirrors))]
    sizes += [lib.read_struct_size(), lib.sense_struct_size(), lib.bus_struct_size()]
    if sizes != [ctypes.sizeof(t) for t in (*mirrors, ReadArgs, SenseArgs, sensor_native.BusArgs)]:
        raise RuntimeError(f"plant kernel: ctypes struct mirrors do not match the C layout {sizes}")
    for name in ("plant_readout", "plant_truth_fill"):
        getattr(lib, name).argtypes = [ctypes.POINTER(ReadArgs)]
        getattr(lib, name).restype = None
    return lib


def load_plant_library_or_none():
    """`load_plant_library()` when MuJoCo's library can be called into, else None."""
    return load_plant_library() if _mujoco_steps() is not None else None


class NativeLoop:
    """`plant_steps` bound to one `Plant`; `run(n)` advances n physics steps."""

    def __init__(self, *, plant, lib, steps: tuple, refresh_steps: int) -> None:
        kernel = tire_native.bind_kernel(plant, lib=lib)
        if kernel is None:
            raise ValueError("plant buffers are not contiguous float64")
        plant._native = kernel  # the Python step path uses the same compiled tire kernel
        slow_fn, slow_pointer = lib.tire_slow_data, ctypes.byref(plant._native_keepalive[2])
        d_address = plant.data._address

        def native_slow() -> None:
            slow_fn(slow_pointer, d_address)

        plant._native_slow = native_slow  # as tire_native's, reading the contacts in C
        self._own_slow = native_slow  # run inside plant_steps unless replaced (a hook)
        m, d, ix, p = plant.model, plant.data, plant.index, plant.params
        contacts = plant.contacts if plant.contacts is not None and plant.contacts.native else None
        if plant.contacts is not None and contacts is None:
            raise ValueError("the contact planes are not bound to the compiled kernel")
        self._contacts = contacts
        self._centres = (  # the wheel centres for the planes in C, not a full mj_kinematics
            None
            if contacts is None
            else WheelCentres(model=m, data=d, bodies=contacts.wheel_bodies, lib=lib, mju=steps[4])
        )
        self._plant = plant
        self.params, arrays = pn.build_params(plant._powertrain)
        self.state = pn.PtState()
        front_l, front_r = plant._front_spin
        st = p.steering
        a = LoopArgs(
            step1=steps[0],
            step2=steps[1],
            m=m._address,
            d=d._address,
            tire=ctypes.addressof(plant._tire_args),
            pp=ctypes.addressof(self.params),
            ps=ctypes.addressof(self.state),
            ctrl=d.ctrl.ctypes.data,
            qvel=d.qvel.ctypes.data,
            qfrc=d.qfrc_applied.ctypes.data,
            armature=m.dof_armature.ctypes.data,
            frictionloss=m.dof_frictionloss.ctypes.data,
            touch=d.sensordata.ctypes.data + 8 * ix.touch_slice.start,
            load_n=plant.load_n.ctypes.data,
            slow=ctypes.addressof(plant._native_keepalive[2]),
            contact=None if contacts is None else ctypes.addressof(contacts.args),
            kinematics=steps[3],
            centres=None if self._centres is None else ctypes.addressof(self._centres.args),
            dt=plant.physics_step_s,
            max_angle=st.max_road_wheel_angle_rad,
            max_rate=st.max_rate_radps,
            lag_factor=plant._lag_factor,
            wheelbase=p.chassis.wheelbase_m,
            track=p.chassis.track_front_m,
            steer=plant._steer,
            steer_target=plant._steer_target,
            driveline_inertia=plant._driveline_inertia,
            rr_torque=plant._rr_torque_nm,
            rr_split=_D4(*plant._rr_split),
            ctrl_l=plant._steer_ctrl[0],
            ctrl_r=plant._steer_ctrl[1],
            front_l=front_l,
            front_r=front_r,
            spin=_I4(*(int(i) for i in ix.spin_dofs)),
            request=-1,
            brake_dirty=1,
            steps=plant._steps,
            refresh=refresh_steps,
        )
        self.args = a
        # steer, steer_target, driveline_inertia, rr_torque, time: adjacent doubles of the struct
        if LoopArgs.time.offset - LoopArgs.steer.offset != 4 * ctypes.sizeof(ctypes.c_double):
            raise RuntimeError("LoopArgs: steer .. time are no longer adjacent doubles")
        first = ctypes.addressof(a) + LoopArgs.steer.offset
        self._state = np.ctypeslib.as_array((ctypes.c_double * 5).from_address(first))
        self.out = a.out  # the last step's PtOut (shares the struct's memory)
        self._keep = (arrays, m, d)
        self._pointer = ctypes.byref(a)
        self._fn = lib.plant_steps
        self._load_n = plant.load_n  # the array the kernel copies the loads into
        self._revision = -1
        self._command = None  # the plant command the struct holds
        self._stale = False  # the Python powertrain lags the C state (`sync_powertrain`)
        self.runs = 0  # `run` calls so far
        self._request, self._slow_in_c = None, None  # as last written into the struct
        self._pulled: tuple = (None, None, None, None)  # steer, target, steps, inertia
        self._contact_args = None if contacts is None else contacts.args
        self.reader = NativeReader(plant=plant, lib=lib, quat2mat=steps[2])

    def run(self, n_steps: int, *, request: int, brake) -> None:
        """Advance `n_steps` physics steps holding the plant's current command. The C struct
        keeps the powertrain state between calls; the Python `Powertrain` gets it back when
        read (`sync_powertrain`, through `Plant.powertrain`)."""
        plant, a = self._plant, self.args
        cmd = plant._command
        if cmd is not self._command:  # a held command is already in the struct
            self._command = cmd
            a.steer_cmd = cmd.road_wheel_angle_rad
            a.throttle = cmd.throttle
            a.brake_bar = cmd.brake_pressure_bar
        if request != self._request:
            a.request = self._request = request
        slow_in_c = plant._native_slow is self._own_slow
        if slow_in_c is not self._slow_in_c:
            a.slow_in_c = self._slow_in_c = slow_in_c
        if brake is not plant._brake_torque:
            plant._brake_torque = brake
            a.brake = _D4(*brake)
            a.brake_dirty = 1
        if plant.load_n is not self._load_n:  # rebound (plant_state does so while settling)
            self._load_n = plant.load_n
            a.load_n = self._load_n.ctypes.data
        pt = plant._powertrain
        if pt.revision != self._revision:  # reset since: take the Python state
            pn.load_state(self.state, pt)
            self._revision = pt.revision
            self._stale = False
        pulled = self._pulled  # the plant's copies of the C state, as the last run left them
        if not (
            plant._steer is pulled[0]
            and plant._steer_target is pulled[1]
            and plant._steps is pulled[2]
            and plant._driveline_inertia is pulled[3]
        ):  # set from Python since: the struct takes them
            a.steer, a.steer_target = plant._steer, plant._steer_target
            a.steps, a.driveline_inertia = plant._steps, plant._driveline_inertia
        fn, pointer, remaining = self._fn, self._pointer, n_steps
        while remaining:
            done = fn(pointer, remaining)
            if done < 0:  # stopped after a step whose slow tire update is the plant's hook
                done = -done
                plant._native_slow()
            remaining -= done
        self._stale = True
        self.runs += 1
        if self._contact_args is not None and self._contact_args.failures:
            self._contacts.check()
        steer, target, inertia, _, time_s = self._state.tolist()  # one read for five fields
        self._pulled = pulled = (steer, target, a.steps, inertia)
        plant._steer, plant._steer_target, plant._steps, plant._driveline_inertia = pulled
        plant.time_s = time_s  # mjData.time after the last step

    def sync_powertrain(self) -> None:
        """Copy the C powertrain state into the Python `Powertrain` if it lags."""
        if self._stale:
            self._stale = False
            pn.store_state(self.state, self._plant._powertrain)


def bind_loop(plant, *, refresh_steps: int) -> NativeLoop | None:
    """The compiled step loop for a `Plant` (slow tire update every `refresh_steps`), or
    None (no compiler, MJDRIVE_NO_NATIVE=1, no libmujoco to call into, or buffers that are
    not contiguous float64)."""
    steps = _mujoco_steps()
    if steps is None:
        record_failure("plant_kernel", "libmujoco's mj_step1/mj_step2 cannot be called into")
    lib = load_plant_library() if steps is not None else None
    if lib is None:
        return None
    try:
        return NativeLoop(plant=plant, lib=lib, steps=steps, refresh_steps=refresh_steps)
    except ValueError as exc:
        record_failure("plant_kernel", f"cannot bind the compiled loop: {exc}")
        return None


__all__ = [
    "LoopArgs",
    "NativeLoop",
    "bind_loop",
    "load_plant_library",
    "load_plant_library_or_none",
]
