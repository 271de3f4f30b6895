"""The ego-vehicle plant: MuJoCo chassis + explicit tires + powertrain + steering + sensors.

Each physics step (default 2 ms): steering actuator (first-order lag tau_s, thesis §3.3.2.1,
and a rate limit) -> `mj_step1` (positions, velocities, contacts, sensors) -> tire forces from
the previous solve's normal loads and the current slip velocities, and aero drag (eq. 2.17),
both vectorised over the wheels (numpy, or the same arithmetic compiled by
`vehicle.tire_native`) -> powertrain drive torque (open differential) -> brakes and rolling
resistance (191 N, thesis §2.6.1, split by normal load) as friction loss on the wheel spin
joints, which also holds a parked car without creep -> `mj_step2`. Springs, dampers, bump
stops and anti-roll bars live in the MJCF. Design and derivations: docs/plant.md.

`_physics_step` is the readable reference (numpy + Python powertrain). When a C compiler is
available (and `MJDRIVE_NO_NATIVE` is not 1) `step` runs the same arithmetic compiled, all of
a call's physics steps in one ctypes call (`vehicle.plant_native`, which also calls
`mj_step1`/`mj_step2`), and `ideal_signals`/`truth` use compiled readers
(`vehicle.readout_native`). Why: profiled on `mjdrive bench plant` (us per physics step, wall)
the Python glue, powertrain and readers cost about 50 on top of MuJoCo's 25-28; see
`vehicle.plant_native` for the breakdown before and after.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import GRAVITY_MPS2, VehicleParams
from mjdrive.models.sedan_mjcf import PHYSICS_STEP_S, build_sedan, corner_geometry, sprung_cg_m
from mjdrive.vehicle import bus
from mjdrive.vehicle.chassis import ChassisIndex, ackermann_angles_rad
from mjdrive.vehicle.native_build import announce_python_path
from mjdrive.vehicle.plant_native import bind_loop, load_plant_library_or_none
from mjdrive.vehicle.plant_state import settle_and_place, steps_for_period
from mjdrive.vehicle.plant_truth import ideal_signals, vehicle_pose, vehicle_truth
from mjdrive.vehicle.powertrain import Powertrain, PowertrainOutput
from mjdrive.vehicle.sensors import IdealSignals, SensorConfig, SensorSuite
from mjdrive.vehicle.tire import TireModel
from mjdrive.vehicle.tire_native import bind_kernel
from mjdrive.vehicle.truth import GroundTruth, VehiclePose
from mjdrive.vehicle.wheel_contact import WheelContacts, add_contact_planes
from mjdrive.world.surface import add_road_surface, add_road_visual

__all__ = ["InitialState", "Plant", "steps_for_period"]

NORMAL_REFRESH_STEPS = 5  # contact normals change with the road, slowly: re-read every 10 ms


@dataclass(frozen=True)
class InitialState:
    """Where and how fast the car starts: road station and offset from the reference line."""

    station_m: float = 0.0
    lateral_offset_m: float = 0.0
    speed_mps: float = 0.0
    heading_error_rad: float = 0.0
    gear: int | None = None


class Plant:
    """One ego vehicle on one road. `step` advances physics; `sense`/`truth` read it.

    `road` is a `world.road.Road`. The wheels touch it through `surface_options["contact"]`:
    "planes" (default; `vehicle.wheel_contact`: a plane per wheel at the analytic road point
    under it, placed every physics step; the other options go to `world.surface.add_road_visual`,
    e.g. `visual=True` for a visual-only road mesh) or "tiles" (the convex tiling of
    `world.surface.add_road_surface`, e.g. with `s_range`). `extra_bodies`
    is a callable, or a sequence of them, each given the dm_control mjcf root before compiling
    (to add other vehicles, e.g. mocap bodies). `model`/`data` are the MuJoCo handles.
    """

    def __init__(
        self,
        *,
        road,
        params: VehicleParams,
        initial: InitialState,
        sensors: SensorConfig,
        rng: np.random.Generator,
        physics_step_s: float = PHYSICS_STEP_S,
        extra_bodies: Callable | Sequence[Callable] | None = None,
        surface_options: dict | None = None,
    ) -> None:
        if not (math.isfinite(physics_step_s) and 0.0 < physics_step_s <= 0.005):
            raise ValueError(f"physics_step_s must lie in (0, 0.005] s, got {physics_step_s!r}")
        self.road = road
        self.params = params
        self.physics_step_s = float(physics_step_s)
        root = build_sedan(params)
        root.option.timestep = self.physics_step_s
        options = dict(surface_options or {})
        self.contact_mode = options.pop("contact", "planes")
        if self.contact_mode == "planes":
            add_contact_planes(root)
            self.surface = add_road_visual(root, road, **options)
        elif self.contact_mode == "tiles":
            self.surface = add_road_surface(root, road, **options)
        else:
            raise ValueError(
                f"surface_options['contact'] must be 'planes' or 'tiles', got {self.contact_mode!r}"
            )
        hooks = (
            []
            if extra_bodies is None
            else ([extra_bodies] if callable(extra_bodies) else list(extra_bodies))
        )
        for hook in hooks:
            hook(root)
        self.model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
        self.data = mujoco.MjData(self.model)
        self.index = ChassisIndex(self.model, params)
        self.contacts = (
            WheelContacts(
                model=self.model, data=self.data, road=road, lib=load_plant_library_or_none()
            )
            if self.contact_mode == "planes"
            else None
        )
        # Constraint time constants follow the step (MuJoCo needs >= 2 steps).
        h2 = 2.0 * self.physics_step_s
        self.model.dof_solref[self.index.spin_dofs, 0] = h2
        tires = self.index.tire_geoms
        self.model.geom_solref[tires, 0] = np.maximum(self.model.geom_solref[tires, 0], h2)
        self.engine_map = load_engine_map(params.powertrain)
        self._powertrain = Powertrain(params=params, engine_map=self.engine_map)
        self.sensor_suite = SensorSuite(config=sensors, rng=rng)
        corners = corner_geometry(params)
        self.static_load_n = np.array([k.static_load_n for k in corners])
        self.imu_offset_m = sprung_cg_m(params)  # IMU at the sprung CG, body frame
        self.tires = TireModel(
            params=params, nominal_load_n=self.static_load_n, dt_s=self.physics_step_s
        )
        self._aero_k = (
            0.5
            * params.aero.air_density_kgpm3
            * params.aero.drag_coefficient
            * (params.aero.frontal_area_m2)
        )
        self._rr_torque_nm = params.tire.rolling_resistance_n * params.tire.radius_m
        self._steer = 0.0
        self._command = bus.DriverCommand(gear=initial.gear)
        self._raw_command: bus.DriverCommand | None = None  # the last `step` argument
        self._gear_request = -1
        self.load_n = self.static_load_n.copy()
        self.normal = np.zeros((4, 3))
        self.time_s = 0.0
        self._steps = 0
        self._driveline_inertia = 0.0
        self._brake_torque = None
        self._steer_target = math.nan
        self._lag_factor = 1.0 - math.exp(-self.physics_step_s / params.steering.actuator_lag_s)
        self._steer_ctrl = [int(a) for a in self.index.steer_actuators]
        self._front_spin = [int(i) for i in self.index.spin_dofs[:2]]
        self._slip = np.zeros((2, 4))
        self._wrench = np.zeros((4, 6))
        self._torque_sign = np.array([1.0, -1.0]) * params.tire.radius_m
        self._normal3 = np.zeros((4, 3, 1))
        self._rr_split = self._rr_torque_nm * self.static_load_n / self.static_load_n.sum()
        self._native = None  # the compiled tire kernel, bound by bind_loop or bind_kernel
        self._loop = None
        self._station = float(initial.station_m)
        self._truth: GroundTruth | None = None
        self._last_output: PowertrainOutput | None = None
        self._output_steps = 0  # the `NativeLoop.runs` `_last_output` was built at
        settle_and_place(self, initial)
        # compiled physics steps and readers (vehicle.plant_native), else numpy/Python
        self._loop = bind_loop(self, refresh_steps=NORMAL_REFRESH_STEPS)
        if self._loop is None:
            self._native = bind_kernel(self)
        announce_python_path(self.compute_path)  # once per process, on stderr
        self.time_s = 0.0
        self.data.time = 0.0

    # ----------------------------------------------------------------------------- stepping
    def steps_for_period(self, period_s: float) -> int:
        """Physics steps in a control/sensor period; refuses a period that is not a multiple."""
        return steps_for_period(period_s=period_s, physics_step_s=self.physics_step_s)

    @property
    def powertrain(self) -> Powertrain:
        """The Python powertrain (the reference model); with the compiled loop its state is
        copied back from C when read, not after every `step`."""
        if self._loop is not None:
            self._loop.sync_powertrain()
        return self._powertrain

    @property
    def last_output(self) -> PowertrainOutput | None:
        """The powertrain's outputs of the last physics step (None before the first)."""
        loop = self._loop
        if loop is not None and self._output_steps != loop.runs:
            self._output_steps = loop.runs
            out = loop.out
            self._last_output = PowertrainOutput(
                drive_torque_nm=out.drive,
                brake_torque_nm=self._brake_torque,
                engine_speed_radps=out.w_e,
                turbine_speed_radps=out.w_t,
                engine_torque_nm=out.t_eng,
                gear=out.gear,
                fuel_rate_gps=out.fuel,
                converter_locked=bool(out.locked),
                driveline_inertia_kgm2=out.j_refl,
            )
        return self._last_output

    @last_output.setter
    def last_output(self, value: PowertrainOutput | None) -> None:
        self._last_output = value

    def step(self, command: bus.DriverCommand, n_steps: int = 1) -> None:
        """Hold `command` for `n_steps` physics steps."""
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        if command is not self._raw_command:  # a held command (the same object) is as before
            self._command = bus.DriverCommand(
                road_wheel_angle_rad=bus.finite_or_zero(command.road_wheel_angle_rad),
                throttle=min(1.0, max(0.0, bus.finite_or_zero(command.throttle))),
                brake_pressure_bar=max(0.0, bus.finite_or_zero(command.brake_pressure_bar)),
                gear=command.gear,
            )
            self._gear_request = self._powertrain._gearbox.checked_request(command.gear)
            self._brake_now = self._powertrain._brakes.torque_nm(self._command.brake_pressure_bar)
            self._raw_command = command
        if self._loop is not None:  # compiled (vehicle.plant_native); sets `time_s` too
            self._loop.run(n_steps, request=self._gear_request, brake=self._brake_now)
        else:
            for _ in range(n_steps):
                self._physics_step()
            self.time_s = float(self.data.time)

    def _steering_step(self) -> None:
        """Road-wheel angle actuator: first-order lag tau_s with a rate limit, then Ackermann."""
        st = self.params.steering
        target = min(
            st.max_road_wheel_angle_rad,
            max(-st.max_road_wheel_angle_rad, self._command.road_wheel_angle_rad),
        )
        if target == self._steer_target and self._steer == target:
            return  # settled: the servos already hold the angles
        h = self.physics_step_s
        rate = (target - self._steer) * self._lag_factor / h
        rate = min(st.max_rate_radps, max(-st.max_rate_radps, rate))
        self._steer += rate * h
        if abs(target - self._steer) < 1e-12:
            self._steer = target
        self._steer_target = target
        left, right = ackermann_angles_rad(
            mean_rad=self._steer,
            wheelbase_m=self.params.chassis.wheelbase_m,
            track_m=self.params.chassis.track_front_m,
        )
        ctrl = self.data.ctrl
        ctrl[self._steer_ctrl[0]] = left
        ctrl[self._steer_ctrl[1]] = right

    @property
    def compute_path(self) -> str:
        """Which plant code runs: "compiled" (whole physics steps in C, `vehicle.plant_native`),
        "compiled-tire" (the C tire kernel inside the Python step) or "python"."""
        if self._loop is not None:
            return "compiled"
        return "compiled-tire" if self._native is not None else "python"

    @property
    def native_tire_kernel(self) -> bool:
        """True when the compiled tire kernel runs the hot path (else numpy)."""
        return self._native is not None

    def refresh_normals(self) -> None:
        """Re-read the road normal under each wheel from the contacts (kept where airborne)."""
        new = self.index.contact_normals(self.data)
        ok = new[:, 2] != 0.0
        self.normal[ok] = new[ok]
        self._normal3 = self.normal[:, :, None].copy()

    def _physics_step(self) -> None:
        """One physics step; the hot path (vectorised over the wheels, locals cached)."""
        m, d, ix = self.model, self.data, self.index
        self._steering_step()
        if self.contacts is not None:
            self.contacts.place()
        mujoco.mj_step1(m, d)
        if self._native is not None:
            self._native()  # the same arithmetic as the numpy block below, compiled
            vx = float(self._native_speed[0])
        else:
            # Corner kinematics (see ChassisIndex.corner_kinematics): slip, road-plane axes.
            vel = d.sensordata[ix.velocimeter_slice]
            local = d.site_xmat[ix.patch_sites].reshape(4, 3, 3)[:, :, :2]
            n = self._normal3
            axes = local - n * (local * n).sum(axis=1)[:, None, :]
            slip = self._slip
            slip[0] = vel[0::3]
            slip[0] -= d.qvel[ix.spin_dofs] * ix.radius_m
            slip[1] = vel[1::3]
            force = self.tires.step(load_n=self.load_n, slip_mps=slip)
            f = force.T[:, None, :]
            wrench = self._wrench
            wrench[:, :3] = (axes * f).sum(axis=2)
            wrench[:, 3:] = (axes * (f[:, :, ::-1] * self._torque_sign)).sum(axis=2)
            d.xfrc_applied[ix.wheel_bodies] = wrench
            # Aero drag (eq. 2.17) along the body x axis, at the sprung CoM.
            xaxis = d.xmat[ix.chassis_body, 0::3]
            vx = float(d.qvel[ix.root_dof : ix.root_dof + 3] @ xaxis)
            d.xfrc_applied[ix.chassis_body, :3] = (-self._aero_k * vx * abs(vx)) * xaxis
        qvel = d.qvel
        # Powertrain: open differential to the front wheels; brakes + rolling resistance as
        # friction loss on the spin joints (opposes rotation, holds at standstill).
        front_l, front_r = self._front_spin
        cmd = self._command
        out = self._powertrain.step(
            dt_s=self.physics_step_s,
            throttle=cmd.throttle,
            brake_pressure_bar=cmd.brake_pressure_bar,
            gear_request=cmd.gear,
            driven_wheel_speed_radps=0.5 * (float(qvel[front_l]) + float(qvel[front_r])),
            vehicle_speed_mps=vx,
        )
        self.last_output = out
        if out.driveline_inertia_kgm2 != self._driveline_inertia:
            # Engine-side inertia turning with the driven wheels: implicit, as armature.
            self._driveline_inertia = out.driveline_inertia_kgm2
            m.dof_armature[front_l] = m.dof_armature[front_r] = 0.5 * out.driveline_inertia_kgm2
        qfrc = d.qfrc_applied
        qfrc[front_l] = qfrc[front_r] = 0.5 * out.drive_torque_nm
        self._steps += 1
        slow = self._steps % NORMAL_REFRESH_STEPS == 0
        if slow or out.brake_torque_nm is not self._brake_torque:
            # Rolling-resistance torque split by load (refreshed every few steps) + brakes.
            self._brake_torque = out.brake_torque_nm
            load = d.sensordata[ix.touch_slice]
            if slow:
                self._rr_split = load * (self._rr_torque_nm / max(float(load.sum()), 1.0))
            m.dof_frictionloss[ix.spin_dofs] = self._brake_torque + self._rr_split
        mujoco.mj_step2(m, d)
        if self._native is not None:
            if slow:
                self.load_n[:] = d.sensordata[ix.touch_slice]
                self._native_slow()  # the block below (normals, slow_update), in C
        else:
            self.load_n[:] = d.sensordata[ix.touch_slice]
            if slow:
                self.refresh_normals()
                vel = d.sensordata[ix.velocimeter_slice]
                self.tires.slow_update(load_n=self.load_n, speed_x_mps=vel[0::3].copy())

    # ------------------------------------------------------------------------------ reading
    @property
    def steer_state_rad(self) -> float:
        """The steering actuator's mean road-wheel angle state."""
        return self._steer

    @property
    def command(self) -> bus.DriverCommand:
        return self._command

    def ideal_signals(self) -> IdealSignals:
        """Noise-free sensor values (the SensorSuite corrupts them)."""
        if self._loop is not None:
            return self._loop.reader.ideal_signals()  # plant_truth's arithmetic, compiled
        return ideal_signals(self)

    def sense(self) -> bus.SensorSample:
        """One sensor-bus sample (call at the sensor rate). With the compiled loop the
        readout and the bus arithmetic run in one C call (`NativeReader.sense`), the same
        numbers as `sensor_suite.sample(ideal_signals())`."""
        if self._loop is not None:
            sample = self._loop.reader.sense()
            if sample is not None:
                return sample
        return self.sensor_suite.sample(self.ideal_signals())

    def truth(self) -> GroundTruth:
        """Exact state, for scoring and plots (computed once per physics time)."""
        if self._truth is not None and self._truth.time_s == self.data.time:
            return self._truth
        if self._loop is not None:
            truth = self._loop.reader.truth(s_guess=self._station)  # compiled vehicle_truth
        else:
            truth = vehicle_truth(self, s_guess=self._station)
        self._station = truth.station_m
        self._truth = truth
        return truth

    def body_pose(self) -> VehiclePose:
        """Body and wheel poses for rendering."""
        return vehicle_pose(self)

    @property
    def gravity_mps2(self) -> float:
        return GRAVITY_MPS2
