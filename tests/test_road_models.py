"""The dual UKF's model functions: first-principles kinematics by finite differences, the tyre and
roll models against direct formulas and fine integration, signs, vectorisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjdrive.estimation import road_models as rm
from mjdrive.models.params import GRAVITY_MPS2, load_vehicle

G = GRAVITY_MPS2
H = 0.45  # IMU height above the roll axis in the kinematics test


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# A 3-D motion: yaw, road grade (public sign, ISO pitch = -grade), bank, body roll, speeds.
def _yaw(t):
    return 0.08 * t + 0.2 * math.sin(0.5 * t)


def _grade(t):
    return 0.06 + 0.03 * math.sin(0.4 * t)


def _bank(t):
    return -0.05 + 0.03 * math.sin(0.3 * t)


def _roll(t):
    return 0.03 * math.sin(5.0 * t)


def _vx(t):
    return 20.0 + 2.0 * math.sin(0.5 * t)


def _vy(t):
    return 0.3 * math.sin(0.7 * t)


def _road_to_inertial(t):
    """R_I<-f for the 3-2-1 sequence yaw, pitch (= -grade), bank (digest §1.1)."""
    return _rz(_yaw(t)) @ _ry(-_grade(t)) @ _rx(_bank(t))


def _body_to_inertial(t):
    return _road_to_inertial(t) @ _rx(_roll(t))


def _derivative(fn, t, eps=1e-4):
    return (fn(t + eps) - fn(t - eps)) / (2.0 * eps)


def _imu_truth(t, road_to_inertial=_road_to_inertial, body_to_inertial=_body_to_inertial):
    """Specific force and angular velocity of a body IMU H above the roll axis, by finite
    differences of inertial positions and rotation matrices (no model equations)."""
    _road_to_inertial, _body_to_inertial = road_to_inertial, body_to_inertial

    def velocity(s):
        return _road_to_inertial(s) @ np.array([_vx(s), _vy(s), 0.0])

    def lever(s):
        return _body_to_inertial(s) @ np.array([0.0, 0.0, H])

    eps = 1e-3
    acc = _derivative(velocity, t) + (lever(t + eps) - 2 * lever(t) + lever(t - eps)) / eps**2
    force_inertial = acc + np.array([0.0, 0.0, G])
    rb = _body_to_inertial(t)
    omega_body = rb.T @ _derivative(_body_to_inertial, t)
    rf = _road_to_inertial(t)
    omega_road = rf.T @ _derivative(_road_to_inertial, t)
    return rb.T @ force_inertial, omega_body[1, 0], omega_road[1, 0]


@pytest.mark.parametrize("t", [0.3, 1.7, 4.2, 7.9, 11.0])
def test_imu_models_match_rigid_body_kinematics(t):
    force, gyro_z, yaw_rate = _imu_truth(t)
    vx_rate = _derivative(_vx, t)
    vy_rate = _derivative(_vy, t)
    roll_acc = (_roll(t + 1e-3) - 2 * _roll(t) + _roll(t - 1e-3)) / 1e-6
    ay_kin = vy_rate + yaw_rate * _vx(t)
    fx = rm.imu_longitudinal(vx_rate, yaw_rate, _vy(t), _grade(t), 0.0, G)
    fy = rm.imu_lateral(ay_kin, _roll(t), roll_acc, _bank(t), _grade(t), H, G)
    gyro = rm.yaw_gyro(yaw_rate, _roll(t), _bank(t), _derivative(_grade, t))
    # neglected: Coriolis of the roll rate 2 r h droll/dt (< 0.03 here), road angular accelerations
    assert fx == pytest.approx(force[0], abs=0.03)
    assert fy == pytest.approx(force[1], abs=0.02)
    assert gyro == pytest.approx(gyro_z, abs=2e-4)
    # the gravity and lever-arm terms are far larger than the tolerance: signs are tested
    assert abs(G * math.sin(_grade(t))) > 0.3
    assert abs(G * math.sin(_bank(t) + _roll(t))) > 0.05 or abs(H * roll_acc) > 0.05


def _speedway_bank(t):
    return -math.radians(60.0) + 0.05 * math.sin(0.8 * t)


def _speedway_road(t):
    """A 60 deg banked turn at 2.5 x the test speed's yaw rate (the speedway's turns)."""
    return _rz(0.37 * t) @ _ry(-_grade(t)) @ _rx(_speedway_bank(t))


@pytest.mark.parametrize("t", [0.3, 1.7, 4.2])
def test_imu_lateral_on_a_60_degree_bank_needs_the_normal_acceleration(t):
    """At 60 deg of bank the body y axis, rolled on the road, picks up the normal specific
    force a_z + g cos(bank) (2 g in a neutral turn): `imu_lateral` with `road_normal_accel`
    matches the rigid-body kinematics; without a_z it misses a_z sin(roll)."""
    body = lambda s: _speedway_road(s) @ _rx(_roll(s))  # noqa: E731
    force, gyro_z, _ = _imu_truth(t, _speedway_road, body)
    omega = _speedway_road(t).T @ _derivative(_speedway_road, t)
    yaw_rate = omega[1, 0]
    ay_kin = _derivative(_vy, t) + yaw_rate * _vx(t)
    roll_acc = (_roll(t + 1e-3) - 2 * _roll(t) + _roll(t - 1e-3)) / 1e-6
    bank, grade = _speedway_bank(t), _grade(t)
    az = rm.road_normal_accel(
        _vx(t), _vy(t), yaw_rate, bank, _derivative(_speedway_bank, t), _derivative(_grade, t)
    )
    fy = rm.imu_lateral(ay_kin, _roll(t), roll_acc, bank, grade, H, G, az_kin=az)
    small_angle = rm.imu_lateral(ay_kin, _roll(t), roll_acc, bank, grade, H, G)
    gyro = rm.yaw_gyro(yaw_rate, _roll(t), bank, _derivative(_grade, t))
    assert abs(az) > 5.0  # psi' sin(bank) V: 0.37 rad/s on 60 deg at 20 m/s, 0.65 g
    assert fy == pytest.approx(force[1], abs=0.05)
    assert abs(small_angle - force[1]) > 0.1 or abs(_roll(t)) < 0.005
    assert gyro == pytest.approx(gyro_z, abs=5e-4)


def test_signs_of_the_public_road_angles():
    """Uphill reads like accelerating; a left-edge-up bank reads +y at rest (ISO, conventions)."""
    uphill = rm.imu_longitudinal(0.0, 0.0, 0.0, math.radians(5.0), 0.0)
    assert uphill == pytest.approx(G * math.sin(math.radians(5.0)))
    left_up = rm.imu_lateral(0.0, 0.0, 0.0, math.radians(4.0), 0.0, H)
    assert left_up > 0.0


@pytest.fixture(scope="module")
def constants():
    return rm.ModelConstants.from_params(load_vehicle("sedan"))


def _random_lateral(rng, n=13):
    scale = np.array([0.5, 0.2, 0.08, 0.02, 0.05, 0.2])
    return rng.standard_normal((n, 6)) * scale


def test_bicycle_matrix_equals_the_tyre_formulas(constants):
    rng = np.random.default_rng(1)
    inputs = rm.LateralInputs(road_wheel_angle_rad=0.03, vx_mps=17.0)
    x = _random_lateral(rng)
    M, b = rm.bicycle_matrix(inputs=inputs, c=constants)
    tyre, f_front, f_rear = rm.tyre_lateral_specific_force(
        x[:, 0], x[:, 1], inputs=inputs, c=constants
    )
    yaw_acc = (constants.l_f_m * f_front - constants.l_r_m * f_rear) / constants.yaw_inertia_kgm2
    np.testing.assert_allclose(x[:, :2] @ M + b, np.c_[tyre, yaw_acc], rtol=1e-12, atol=1e-12)


def test_lateral_process_matches_fine_integration_of_the_derivatives(constants):
    """One filter step (sub-stepped Heun) against RK4 at 1 ms of the same ODE: within 5 % of
    the change over the step for every state at low speed, 4 % at highway speed."""
    rng = np.random.default_rng(2)
    x = _random_lateral(rng, 5)
    for vx, tol in ((4.0, 0.05), (25.0, 0.04)):
        inputs = rm.LateralInputs(road_wheel_angle_rad=0.02, vx_mps=vx, grade_rad=0.04)
        ref = x.copy()
        h = 1e-3
        for _ in range(20):
            k1 = rm.lateral_derivatives(ref, inputs=inputs, c=constants)[0]
            k2 = rm.lateral_derivatives(ref + 0.5 * h * k1, inputs=inputs, c=constants)[0]
            k3 = rm.lateral_derivatives(ref + 0.5 * h * k2, inputs=inputs, c=constants)[0]
            k4 = rm.lateral_derivatives(ref + h * k3, inputs=inputs, c=constants)[0]
            ref = ref + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = rm.lateral_process(x, dt=0.02, inputs=inputs, c=constants)
        change = np.abs(ref - x).max(axis=0)
        err = np.abs(step - ref).max(axis=0)
        assert np.all(err <= tol * change + 1e-12), (vx, err, change)


def test_lateral_substeps_grow_at_low_speed(constants):
    fast = rm.lateral_substeps(dt=0.02, vx_mps=25.0, c=constants)
    slow = rm.lateral_substeps(dt=0.02, vx_mps=0.0, c=constants)
    assert slow > fast >= 1


def test_roll_equilibrium_on_a_bank_at_rest(constants):
    """At rest (a_y = 0) the static roll of eq. 2.23 gives roll_acc = 0 and f_y = g sin(total)."""
    c = constants
    bank = math.radians(5.0)
    k_eff = c.roll_stiffness_nmprad
    roll = 0.0
    for _ in range(50):  # k roll = m_s h g sin(roll + bank)
        roll = c.sprung_mass_kg * c.roll_arm_m * G * math.sin(roll + bank) / k_eff
    # tyre force holding the car: (F_f + F_r)/m = g sin(bank), i.e. a_y = 0
    inputs = rm.LateralInputs(road_wheel_angle_rad=0.0, vx_mps=0.0)
    M, b = rm.bicycle_matrix(inputs=inputs, c=c)
    vy = G * math.sin(bank) / M[0, 0]
    x = np.array([[vy, 0.0, bank, 0.0, roll, 0.0]])
    xdot, ay_kin, roll_acc = rm.lateral_derivatives(x, inputs=inputs, c=c)
    assert ay_kin[0] == pytest.approx(0.0, abs=1e-9)
    assert roll_acc[0] == pytest.approx(0.0, abs=1e-9)
    assert roll > 0.0  # a left-edge-up bank rolls the body further right-side-down (ISO +)
    z = rm.lateral_measurement(x, inputs=inputs, c=c)
    assert z[0, 0] == pytest.approx(G * math.sin(bank + roll), rel=1e-9)


def test_longitudinal_process_keeps_the_specific_force_under_a_grade_change(constants):
    """With no force-model change, a grade change alters dvx/dt but not what the accelerometer
    reads (it measures the non-gravitational force): a finite-difference check of the coupling."""
    x = np.array([[22.0, 0.3, 0.05, 0.01], [15.0, -1.0, -0.03, -0.02]])
    inputs = rm.LongitudinalInputs()
    z0 = rm.longitudinal_measurement(x, inputs=inputs, c=constants)
    for dt in (0.02, 0.01):
        x1 = rm.longitudinal_process(x, dt=dt, inputs=inputs, c=constants)
        z1 = rm.longitudinal_measurement(x1, inputs=inputs, c=constants)
        drag = 2 * constants.drag_n_per_mps2 / constants.mass_kg * x[:, 0] * x[:, 1] * dt
        np.testing.assert_allclose(z1[:, 1] - z0[:, 1], -drag * (1 + 0.012), atol=2e-4 * dt / 0.02)
        np.testing.assert_allclose(x1[:, 0], x[:, 0] + dt * x[:, 1])
        np.testing.assert_allclose(x1[:, 2], x[:, 2] + dt * x[:, 3])


def test_models_are_vectorised_row_by_row(constants):
    rng = np.random.default_rng(3)
    x = _random_lateral(rng)
    inputs = rm.LateralInputs(road_wheel_angle_rad=-0.01, vx_mps=12.0, grade_rad=0.02)
    for fn in (rm.lateral_measurement,):
        whole = fn(x, inputs=inputs, c=constants)
        rows = np.vstack([fn(x[i : i + 1], inputs=inputs, c=constants) for i in range(len(x))])
        np.testing.assert_allclose(whole, rows, rtol=1e-13)
    whole = rm.lateral_process(x, dt=0.02, inputs=inputs, c=constants)
    rows = np.vstack(
        [rm.lateral_process(x[i : i + 1], dt=0.02, inputs=inputs, c=constants) for i in range(13)]
    )
    np.testing.assert_allclose(whole, rows, rtol=1e-13)


def test_pitch_gradient_from_the_suspension():
    p = load_vehicle("sedan")
    c = rm.ModelConstants.from_params(p)
    # m_s (h - r_w) / (2 (k_f l_f^2 + k_r l_r^2)): about 0.07 deg per m/s^2 for the sedan
    assert math.degrees(c.pitch_gradient_radpmps2) == pytest.approx(0.07, abs=0.02)
    assert (
        rm.ModelConstants.from_params(p, pitch_gradient_radpmps2=0.0).pitch_gradient_radpmps2 == 0
    )


def test_lateral_measurement_is_the_imu_models_of_the_lateral_dynamics(constants):
    """The inlined measurement equals imu_lateral / yaw_gyro of lateral_derivatives' outputs."""
    rng = np.random.default_rng(4)
    x = _random_lateral(rng)
    inputs = rm.LateralInputs(
        road_wheel_angle_rad=0.02, vx_mps=18.0, grade_rad=0.05, grade_rate_radps=0.01
    )
    _, ay_kin, roll_acc = rm.lateral_derivatives(x, inputs=inputs, c=constants)
    z = rm.lateral_measurement(x, inputs=inputs, c=constants)
    az = rm.road_normal_accel(inputs.vx_mps, x[:, 0], x[:, 1], x[:, 2], x[:, 3], 0.01)
    fy = rm.imu_lateral(ay_kin, x[:, 4], roll_acc, x[:, 2], 0.05, constants.roll_arm_m, az_kin=az)
    gyro = rm.yaw_gyro(x[:, 1], x[:, 4], x[:, 2], 0.01)
    np.testing.assert_allclose(z[:, 0], fy, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(z[:, 1], gyro, rtol=1e-12, atol=1e-14)
