"""Compiled readers for `Plant.ideal_signals` and `Plant.truth` (the vehicle-side arithmetic).

Why: at the 100 Hz bus rate `vehicle.plant_truth.ideal_signals` cost about 25 us a call
(14 us of it the IMU's small numpy products) and `vehicle_truth` about 56 us (22 us road
projection, 11 us road frame, the rest body-frame arithmetic and list conversions); spread
over the 5 physics steps of a tick that was more than the whole per-step budget of issue 3.
`plant_readout` below computes, from `mjData` in one ctypes call, what `plant_truth` computes
in Python: the IMU specific force at the sprung CG (a_o + alpha x r + omega x (omega x r) - g
in body axes), rates, wheel speeds, road-wheel angle, and, given the road normal under the
car, the road-plane kinematics of `GroundTruth` (same formulas, same operation order, the
body rotation from MuJoCo's own `mju_quat2Mat`). On the roads `vehicle.plant_truth_native`
covers, the road projection and angles run in C too (`plant_truth_road`); elsewhere the
projection stays in Python (`world.road`) and of the road frame only the normal and angles
are evaluated (the formula of `vehicle.truth.road_frame_fast`). `plant_sense` is
`Plant.sense` in one call: the ring advance of the bus (`vehicle.sensor_native`), the
readout, the bus's ideal row and its corruption.
`vehicle.plant_truth` remains the reference and the path with `MJDRIVE_NO_NATIVE=1`;
tests/test_powertrain_native.py and tests/test_plant_truth_native.py check that both give the
same signals, bus samples and truth.
"""

from __future__ import annotations

import ctypes
import math
from functools import partial

import numpy as np

from mjdrive.vehicle.bus import SensorSample
from mjdrive.vehicle.plant_truth import _powertrain_values
from mjdrive.vehicle.plant_truth_native import pack_projection
from mjdrive.vehicle.sensors import BUS_COLUMNS, IdealSignals
from mjdrive.vehicle.truth import GroundTruth, road_frame_fast, wrap_angle

READ_SOURCE = r"""
typedef void (*quat2mat_fn)(double *, const double *);
typedef struct {
    const mjData *d; quat2mat_fn quat2mat;
    double imu[3]; double normal[3]; double g, radius;
    double out[24]; double tout[12];
    int q0, v0, steer_a, steer_b, spin[4];
} ReadArgs;

int read_struct_size(void) { return (int)sizeof(ReadArgs); }

/* out: 0 time, 1-3 specific force (body), 4 yaw rate, 5 roll rate, 6-9 wheel speeds,
   10 road-wheel angle, 11-13 position, 14-22 body rotation (row major). */
void plant_readout(ReadArgs *a) {
    const mjData *d = a->d;
    const double *qpos = d->qpos, *qvel = d->qvel, *qacc = d->qacc;
    int v0 = a->v0;
    double *o = a->out, *r = o + 14;
    a->quat2mat(r, qpos + a->q0 + 3);
    const double *w = qvel + v0 + 3, *al = qacc + v0 + 3, *p = a->imu;
    double acc[3] = {qacc[v0], qacc[v0 + 1], qacc[v0 + 2]};
    acc[2] += a->g;
    double wr[3] = {w[1] * p[2] - w[2] * p[1], w[2] * p[0] - w[0] * p[2],
                    w[0] * p[1] - w[1] * p[0]};
    double ar[3] = {al[1] * p[2] - al[2] * p[1], al[2] * p[0] - al[0] * p[2],
                    al[0] * p[1] - al[1] * p[0]};
    double wwr[3] = {w[1] * wr[2] - w[2] * wr[1], w[2] * wr[0] - w[0] * wr[2],
                     w[0] * wr[1] - w[1] * wr[0]};
    for (int j = 0; j < 3; ++j) {
        double rt = r[j] * acc[0] + r[3 + j] * acc[1] + r[6 + j] * acc[2];
        o[1 + j] = rt + ar[j] + wwr[j];
    }
    o[0] = d->time;
    o[4] = qvel[v0 + 5];
    o[5] = qvel[v0 + 3];
    for (int k = 0; k < 4; ++k) o[6 + k] = qvel[a->spin[k]] * a->radius;
    o[10] = 0.5 * (qpos[a->steer_a] + qpos[a->steer_b]);
    for (int k = 0; k < 3; ++k) o[11 + k] = qpos[a->q0 + k];
}

static double dot3(const double *a, const double *b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* bus_advance, plant_readout, then the bus's ideal row (vehicle.sensors._COLUMNS: specific
   force, yaw and roll rates, hand-wheel angle, engine and turbine speeds, engine torque,
   brake pressure, the four wheel speeds, gear) written into history row bus->head, then
   bus_corrupt (the bus sample of SensorSuite.sample_filled). */
typedef struct {
    ReadArgs *read; const PtOut *pt; BusArgs *bus; double steer_ratio, brake_bar;
} SenseArgs;

int sense_struct_size(void) { return (int)sizeof(SenseArgs); }

void plant_sense(SenseArgs *s) {
    bus_advance(s->bus);
    plant_readout(s->read);
    const double *o = s->read->out;
    const PtOut *pt = s->pt;
    BusArgs *b = s->bus;
    double *row = b->hist + (long)b->head * b->n;
    row[0] = o[1]; row[1] = o[2]; row[2] = o[3];
    row[3] = o[4]; row[4] = o[5]; row[5] = o[10] * s->steer_ratio;
    row[6] = pt->w_e; row[7] = pt->w_t; row[8] = pt->t_eng; row[9] = s->brake_bar;
    for (int k = 0; k < 4; ++k) row[10 + k] = o[6 + k];
    row[14] = (double)pt->gear;
    bus_sample(b);
}

/* After plant_readout, with normal[] the road normal: tout = vx, vy, speed, yaw rate,
   sideslip, ax, ay, roll, roll rate, yaw (vehicle.plant_truth.vehicle_truth). */
void plant_truth_fill(ReadArgs *a) {
    const double *r = a->out + 14, *n = a->normal;
    const double *qvel = a->d->qvel, *qacc = a->d->qacc;
    int v0 = a->v0;
    double bx[3] = {r[0], r[3], r[6]}, by[3] = {r[1], r[4], r[7]}, bz[3] = {r[2], r[5], r[8]};
    double c = dot3(bx, n);
    double ex[3];
    for (int i = 0; i < 3; ++i) ex[i] = bx[i] - c * n[i];
    double norm = sqrt(dot3(ex, ex));
    for (int i = 0; i < 3; ++i) ex[i] = ex[i] / norm;
    double ey[3] = {n[1] * ex[2] - n[2] * ex[1], n[2] * ex[0] - n[0] * ex[2],
                    n[0] * ex[1] - n[1] * ex[0]};
    const double *vel = qvel + v0, *w = qvel + v0 + 3, *acc = qacc + v0;
    double omega[3];
    for (int i = 0; i < 3; ++i)
        omega[i] = r[3 * i] * w[0] + r[3 * i + 1] * w[1] + r[3 * i + 2] * w[2];
    double *t = a->tout;
    t[0] = dot3(vel, ex);
    t[1] = dot3(vel, ey);
    t[2] = sqrt(dot3(vel, vel));
    t[3] = dot3(omega, n);
    t[4] = fabs(t[0]) > 0.1 ? atan2(t[1], t[0]) : 0.0;
    t[5] = dot3(acc, ex);
    t[6] = dot3(acc, ey);
    t[7] = atan2(dot3(by, n), dot3(bz, n));
    t[8] = dot3(omega, ex);
    t[9] = atan2(bx[1], bx[0]);
}
"""


class ReadArgs(ctypes.Structure):
    """Mirror of the C `ReadArgs`."""

    _fields_ = [
        ("d", ctypes.c_void_p),
        ("quat2mat", ctypes.c_void_p),
        ("imu", ctypes.c_double * 3),
        ("normal", ctypes.c_double * 3),
        ("g", ctypes.c_double),
        ("radius", ctypes.c_double),
        ("out", ctypes.c_double * 24),
        ("tout", ctypes.c_double * 12),
        ("q0", ctypes.c_int),
        ("v0", ctypes.c_int),
        ("steer_a", ctypes.c_int),
        ("steer_b", ctypes.c_int),
        ("spin", ctypes.c_int * 4),
    ]


class SenseArgs(ctypes.Structure):
    """Mirror of the C `SenseArgs`."""

    _fields_ = [(name, ctypes.c_void_p) for name in ("read", "pt", "bus")] + [
        (name, ctypes.c_double) for name in ("steer_ratio", "brake_bar")
    ]


# The IdealSignals fields (and index) of the bus row `plant_sense` writes, in its order; must
# be `vehicle.sensors.BUS_COLUMNS`'s (checked when a reader binds a suite).
SENSE_ROW = (
    *(("specific_force_mps2", i) for i in range(3)),
    ("yaw_rate_radps", None),
    ("roll_rate_radps", None),
    ("steering_wheel_angle_rad", None),
    ("engine_speed_radps", None),
    ("turbine_speed_radps", None),
    ("engine_torque_nm", None),
    ("brake_pressure_bar", None),
    *(("wheel_speed_mps", i) for i in range(4)),
    ("gear", None),
)


class NativeReader:
    """`plant_readout`/`plant_truth_fill` bound to one `Plant`."""

    def __init__(self, *, plant, lib, quat2mat: int) -> None:
        ix = plant.index
        a, b = (int(i) for i in ix.steer_qpos)
        self._plant = plant
        self.args = ReadArgs(
            d=plant.data._address,
            quat2mat=quat2mat,
            imu=(ctypes.c_double * 3)(*plant.imu_offset_m),
            g=plant.gravity_mps2,
            radius=ix.radius_m,
            q0=ix.root_qpos,
            v0=ix.root_dof,
            steer_a=a,
            steer_b=b,
            spin=(ctypes.c_int * 4)(*(int(i) for i in ix.spin_dofs)),
        )
        pointer = ctypes.byref(self.args)
        read, fill = lib.plant_readout, lib.plant_truth_fill
        self._read = partial(read, pointer)  # (partial: no Python frame per call)
        self._fill = partial(fill, pointer)
        self._out = np.ctypeslib.as_array(self.args.out)
        self._tout = np.ctypeslib.as_array(self.args.tout)
        self._normal = np.ctypeslib.as_array(self.args.normal)
        self._touch = plant.data.sensordata[ix.touch_slice]  # a view: loads after mj_step2
        self._steer_ratio = plant.params.steering.ratio
        self._lib = lib
        packed = pack_projection(plant.road)  # the road projection in C, where it applies
        self._proj = None
        if packed is not None:
            self._proj, self._proj_keep = packed
            self._res = np.ctypeslib.as_array(self._proj.res)
            truth_road, proj = lib.plant_truth_road, ctypes.byref(self._proj)
            self._truth_road = partial(truth_road, pointer, proj)
        self._suite = None  # the SensorSuite `sense` is bound to
        self._sense = None  # its compiled fill (`plant_sense`), or None
        pv = getattr(plant.road, "plan_view", None)  # as road_frame_fast decides
        self._scalar_road = (
            pv is not None and hasattr(pv, "pose") and hasattr(plant.road, "elevation")
        )

    def _road_angles(self, road, station: float, offset: float) -> tuple[float, float, float]:
        """(heading, bank, grade) at a station; writes the road normal for `plant_truth_fill`.
        The normal of `vehicle.truth.road_frame_fast` (same scalar evaluators and formula),
        without building the whole `RoadFrame`."""
        _, _, heading, _ = road.plan_view.pose(station)
        _, dz = road.elevation.value_and_slope(station)
        bank, _ = road.superelevation.value_and_slope(station)
        lateral = getattr(road, "lateral", None)
        if lateral is not None:  # the local bank of the cross-section (crossfall, shape)
            bank += lateral.bank_offset(station, offset)
        grade = math.atan(dz)
        ch, sh = math.cos(heading), math.sin(heading)
        cg, sg = math.cos(grade), math.sin(grade)
        cb, sb = math.cos(bank), math.sin(bank)
        n = self._normal
        n[0], n[1], n[2] = sh * sb - sg * cb * ch, -sg * cb * sh - ch * sb, cg * cb
        return heading, bank, grade

    def _powertrain_values(self) -> tuple[float, float, float, int, float]:
        """`plant_truth._powertrain_values` read from the compiled loop's outputs (the same
        numbers `Plant.last_output` is built from, without building it)."""
        loop = self._plant._loop
        if loop is None or not loop.runs:
            return _powertrain_values(self._plant)
        out = loop.out
        return out.w_e, out.w_t, out.t_eng, out.gear, out.fuel

    def _bind_sense(self, suite) -> None:
        """Bind `plant_sense` to `suite`'s buffers (when its bus arithmetic is compiled)."""
        self._suite, self._sense, self._sense_command = suite, None, None
        self._stepped = False  # a compiled step has run (the powertrain outputs are C's)
        if not suite.compiled:
            return
        columns = tuple((field, index) for _, field, index in BUS_COLUMNS)
        if columns != SENSE_ROW:
            raise RuntimeError("plant_sense writes a bus row that is not vehicle.sensors'")
        loop = self._plant._loop
        self._sense_args = args = SenseArgs(
            read=ctypes.addressof(self.args),
            pt=ctypes.addressof(loop.out),
            bus=ctypes.addressof(suite.bus_args),
            steer_ratio=self._steer_ratio,
        )
        fn, pointer = self._lib.plant_sense, ctypes.byref(args)
        self._sense = partial(fn, pointer)

    def sense(self) -> SensorSample | None:
        """`Plant.sense` with the readout, the bus's ideal row and its corruption in one C
        call (`plant_sense`, into `SensorSuite.sample_filled`): the numbers of
        `suite.sample(ideal_signals())`. None where that does not apply (the suite's bus
        arithmetic not compiled, or no compiled step run yet: the powertrain outputs are
        the Python ones)."""
        plant = self._plant
        suite = plant.sensor_suite
        if suite is not self._suite:
            self._bind_sense(suite)
        if self._sense is None or not (self._stepped or plant._loop.runs):
            return None
        self._stepped = True
        command = plant._command
        if command is not self._sense_command:  # the brake pressure the bus reports
            self._sense_command = command
            self._sense_args.brake_bar = command.brake_pressure_bar
        return suite.sample_filled(plant.data.time, self._sense)

    def ideal_signals(self) -> IdealSignals:
        """`vehicle.plant_truth.ideal_signals`, the arithmetic compiled."""
        plant = self._plant
        self._read()
        o = self._out
        v = o[:11].tolist()
        engine_speed, turbine_speed, engine_torque, gear, _ = self._powertrain_values()
        return IdealSignals(
            time_s=v[0],
            specific_force_mps2=o[1:4].copy(),
            yaw_rate_radps=v[4],
            roll_rate_radps=v[5],
            wheel_speed_mps=o[6:10].copy(),
            steering_wheel_angle_rad=v[10] * self._steer_ratio,
            engine_speed_radps=engine_speed,
            turbine_speed_radps=turbine_speed,
            engine_torque_nm=engine_torque,
            brake_pressure_bar=float(plant.command.brake_pressure_bar),
            gear=gear,
        )

    def truth(self, *, s_guess: float | None) -> GroundTruth:
        """`vehicle.plant_truth.vehicle_truth`, the body-frame arithmetic compiled; on the
        roads `vehicle.plant_truth_native` covers, the road projection and angles too."""
        plant = self._plant
        if self._proj is not None and s_guess is not None:
            self._proj.s_guess = s_guess
            self._truth_road()
            time_s, _, _, _, _, _, _, _, _, _, rwa, x, y, z = self._out[:14].tolist()
            station, offset, heading, bank, grade = self._res.tolist()
        else:
            self._read()
            time_s, _, _, _, _, _, _, _, _, _, rwa, x, y, z = self._out[:14].tolist()
            road = plant.road
            proj = road.project(x, y, s_guess=s_guess)
            station, offset = float(proj.s_m), float(proj.t_m)
            if self._scalar_road:
                heading, bank, grade = self._road_angles(road, station, offset)
            else:
                frame = road_frame_fast(road, station_m=station, offset_m=offset)
                self._normal[:] = frame.normal
                heading, bank, grade = frame.heading_rad, frame.bank_rad, frame.grade_rad
            self._fill()
        vx, vy, speed, yaw_rate, sideslip, ax, ay, roll, roll_rate, yaw = self._tout[:10].tolist()
        engine_speed, _, _, gear, fuel = self._powertrain_values()
        return GroundTruth(  # positionally, in TRUTH_FIELDS order (half a keyword call's cost)
            time_s,
            x,
            y,
            z,
            yaw,
            vx,
            vy,
            speed,
            yaw_rate,
            sideslip,
            ax,
            ay,
            roll,
            roll_rate,
            bank,
            grade,
            station,
            offset,
            wrap_angle(yaw - heading),
            rwa,
            engine_speed,
            gear,
            fuel,
            self._touch.copy(),
        )


# GroundTruth's fields in their order, as `NativeReader.truth` passes them (checked against the
# dataclass by tests/test_plant_truth_native.py).
TRUTH_FIELDS = (
    "time_s",
    "x_m",
    "y_m",
    "z_m",
    "yaw_rad",
    "vx_mps",
    "vy_mps",
    "speed_mps",
    "yaw_rate_radps",
    "sideslip_rad",
    "ax_mps2",
    "ay_mps2",
    "roll_rad",
    "roll_rate_radps",
    "road_bank_rad",
    "road_grade_rad",
    "station_m",
    "lateral_offset_m",
    "heading_error_rad",
    "road_wheel_angle_rad",
    "engine_speed_radps",
    "gear",
    "fuel_rate_gps",
    "wheel_normal_load_n",
)


__all__ = ["READ_SOURCE", "SENSE_ROW", "TRUTH_FIELDS", "NativeReader", "ReadArgs", "SenseArgs"]
