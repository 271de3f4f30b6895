"""Process and measurement models of the dual UKF (thesis eq. 2.14-2.29, corrected).

Every model is a plain function of a sigma-point array `x` of shape (n_sigma, n) and returns an
array of shape (n_sigma, n) or (n_sigma, m); scalar inputs broadcast. Public signs throughout:
`grade` positive uphill (thesis theta_r = -grade), `bank` positive left edge up (ISO roll, thesis
phi_r), `roll` body roll relative to the road, ISO (right side down).

Longitudinal state: [vx, vx_rate, grade, grade_rate] (thesis eq. 2.24 state set), optionally
with an accelerometer bias observed against the absolute force model (docs/dual-ukf.md §3).
Lateral state: [vy, yaw_rate, bank, bank_rate, roll, roll_rate]: thesis eq. 2.27 without its
redundant vy_rate (the tyre model determines it; digest "recommended consistent version") and with
a bank rate, the lateral twin of the grade rate (a random-walk bank lags superelevation run-offs).
Lumped lateral state (ablation, prior work): [vy, yaw_rate, bank_plus_roll, its rate].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams

LONG_STATES = ("vx_mps", "vx_rate_mps2", "grade_rad", "grade_rate_radps", "ax_bias_mps2")
LAT_STATES = (
    "vy_mps",
    "yaw_rate_radps",
    "bank_rad",
    "bank_rate_radps",
    "roll_rad",
    "roll_rate_radps",
)
LUMPED_STATES = ("vy_mps", "yaw_rate_radps", "bank_rad", "bank_rate_radps")
LONG_MEASUREMENTS = ("vx_wheel", "ax", "force_model")
LAT_MEASUREMENTS = ("ay", "yaw_rate")


@dataclass(frozen=True, slots=True)
class ModelConstants:
    """Nominal constants of the models, taken once from `VehicleParams`.

    Cornering stiffnesses are per axle (2 C of eq. 2.20-2.21). `pitch_gradient_radpmps2` is the
    static body pitch (nose up, in the grade sense) per m/s^2 of road-plane longitudinal specific
    force; it tilts the accelerometer (not in the thesis, which neglects body pitch).
    """

    mass_kg: float
    l_f_m: float
    l_r_m: float
    c_front_axle_nprad: float
    c_rear_axle_nprad: float
    yaw_inertia_kgm2: float
    sprung_mass_kg: float
    roll_arm_m: float  # h_R, also the IMU height above the roll axis (IMU at the sprung CG)
    roll_inertia_eq_kgm2: float  # I_xx + m_s h_R^2 of eq. 2.23
    roll_stiffness_nmprad: float
    roll_damping_nmsprad: float
    drag_n_per_mps2: float  # 0.5 rho C_d A of eq. 2.17
    pitch_gradient_radpmps2: float
    min_speed_mps: float  # the tyre slip angles use max(vx, this) (the linear model is singular)
    gravity_mps2: float = GRAVITY_MPS2
    # bank-rotation kinematics (docs/dual-ukf.md §12): the CG's height above the road's bank
    # axis (0: off)
    bank_height_m: float = 0.0

    @classmethod
    def from_params(
        cls,
        params: VehicleParams,
        *,
        pitch_gradient_radpmps2: float | None = None,
        min_speed_mps: float = 3.0,
        bank_rotation: bool = False,
    ) -> ModelConstants:
        """Constants from the nominal parameter set. The default pitch gradient assumes the
        suspension reacts longitudinal forces at wheel-centre height with no anti-dive geometry:
        m_s (h_cg - r_w) / (2 (k_f l_f^2 + k_r l_r^2)). `bank_rotation`: the lateral model
        carries the CG's acceleration h p' from the road's rotation about its bank axis
        (`lateral_derivatives`), h the CG height."""
        c, s, t = params.chassis, params.suspension, params.tire
        h_r = c.roll_arm_m
        if pitch_gradient_radpmps2 is None:
            k_pitch = 2.0 * (
                s.spring_rate_front_npm * c.cg_to_front_axle_m**2
                + s.spring_rate_rear_npm * c.cg_to_rear_axle_m**2
            )
            pitch_gradient_radpmps2 = c.sprung_mass_kg * (c.cg_height_m - t.radius_m) / k_pitch
        return cls(
            mass_kg=c.mass_kg,
            l_f_m=c.cg_to_front_axle_m,
            l_r_m=c.cg_to_rear_axle_m,
            c_front_axle_nprad=2.0 * t.cornering_stiffness_front_nprad,
            c_rear_axle_nprad=2.0 * t.cornering_stiffness_rear_nprad,
            yaw_inertia_kgm2=c.yaw_inertia_kgm2,
            sprung_mass_kg=c.sprung_mass_kg,
            roll_arm_m=h_r,
            roll_inertia_eq_kgm2=c.roll_inertia_kgm2 + c.sprung_mass_kg * h_r**2,
            roll_stiffness_nmprad=s.roll_stiffness_nmprad(c),
            roll_damping_nmsprad=s.roll_damping_nmsprad(c),
            drag_n_per_mps2=0.5
            * params.aero.air_density_kgpm3
            * params.aero.drag_coefficient
            * params.aero.frontal_area_m2,
            pitch_gradient_radpmps2=float(pitch_gradient_radpmps2),
            min_speed_mps=min_speed_mps,
            bank_height_m=c.cg_height_m if bank_rotation else 0.0,
        )


@dataclass(frozen=True, slots=True)
class LongitudinalInputs:
    """Per-step inputs of the longitudinal models.

    `accel_increment_mps2`: change over the step of the force-model specific force (eq. 2.14-2.16
    without gravity) plus the change of r v_y; `yaw_rate_times_vy`: r v_y from the lateral filter's
    previous estimate (Fig. 2.2).
    """

    accel_increment_mps2: float = 0.0
    yaw_rate_times_vy: float = 0.0
    rotating_mass_ratio: float = 0.0  # (4 J_w + J_e (i_g i_f)^2) / (m r_w^2) in the engaged gear


@dataclass(frozen=True, slots=True)
class LateralInputs:
    """Per-step inputs of the lateral models: road-wheel angle (eq. 2.20) and the longitudinal
    filter's previous vx, grade and grade rate (Fig. 2.2)."""

    road_wheel_angle_rad: float
    vx_mps: float
    grade_rad: float = 0.0
    grade_rate_radps: float = 0.0


# --- kinematics of a body-fixed IMU at the sprung CG (first principles, docs/dual-ukf.md §2) ---


def imu_longitudinal(vx_rate, yaw_rate, vy, grade, pitch_gradient: float, g: float = GRAVITY_MPS2):
    """Specific force along body x: (dvx/dt - r vy + g sin grade) tilted by the body pitch.

    Replaces eq. 2.25, which has no gravity term (digest CN 1). Road-plane specific force
    a = vx_rate - r vy + g sin(grade); the pitched body adds g cos(grade) * pitch_gradient * a.
    """
    road = vx_rate - yaw_rate * vy + g * np.sin(grade)
    return road * (1.0 + g * np.cos(grade) * pitch_gradient)


def imu_lateral(
    ay_kin, roll, roll_acc, bank, grade, roll_arm: float, g: float = GRAVITY_MPS2, az_kin=0.0
):
    """Specific force along body y: a_y cos(roll) + a_z sin(roll) - h_R roll_acc
    + g cos(grade) sin(bank + roll).

    Replaces eq. 2.28 (no gravity term, wrong sign of r vx, h_R times a rate; digest CN 1-3).
    `ay_kin` is the kinematic lateral acceleration dvy/dt + r vx of the road frame, `az_kin` its
    normal acceleration (`road_normal_accel`): the body y axis (0, cos roll, sin roll) in the
    road frame picks up the normal specific force a_z + g cos(grade) cos(bank) times sin(roll).
    The thesis drops a_z (small angles on a flat road); in a 60 deg banked turn it is 1.5 g.
    """
    return (
        ay_kin * np.cos(roll)
        + az_kin * np.sin(roll)
        - roll_arm * roll_acc
        + g * np.cos(grade) * np.sin(bank + roll)
    )


def road_pitch_rate(yaw_rate, bank, grade_rate):
    """Pitch rate of the road frame q_f = (-grade_rate + r sin bank) / cos bank (eq. 2.8, thesis
    theta_r = -grade): a car turning on a bank pitches in the road frame, r tan(bank)."""
    return (yaw_rate * np.sin(bank) - grade_rate) / np.cos(bank)


def road_normal_accel(vx, vy, yaw_rate, bank, bank_rate, grade_rate):
    """Kinematic acceleration along the road normal, (omega x v)_z = p_f v_y - q_f v_x with the
    road frame's roll rate p_f = bank rate and pitch rate q_f (`road_pitch_rate`): on a bank
    phi at speed V on radius R it is V^2 sin(phi) / R (14.7 m/s^2 on the speedway's 60 deg)."""
    return bank_rate * vy - road_pitch_rate(yaw_rate, bank, grade_rate) * vx


def yaw_gyro(yaw_rate, roll, bank, grade_rate):
    """Body-axis yaw rate, eq. 2.13: r cos(roll) - q_f sin(roll), with the road pitch rate
    q_f = (-grade_rate + r sin bank) / cos bank from eq. 2.8 (thesis theta_r = -grade)."""
    return yaw_rate * np.cos(roll) - road_pitch_rate(yaw_rate, bank, grade_rate) * np.sin(roll)


# --- longitudinal filter (eq. 2.24-2.26, corrected) ---


def longitudinal_process(
    x: np.ndarray, *, dt: float, inputs: LongitudinalInputs, c: ModelConstants
) -> np.ndarray:
    """One step of eq. 2.32 for [vx, vx_rate, grade, grade_rate (, ax_bias: a random walk)].

    vx_rate = a_F - g sin(grade) + r vy + da with a force-model error da that is a random walk
    (digest recommended version), written in the thesis's state vx_rate: its increment is the
    force-model increment minus g cos(grade) dt grade_rate minus the drag increment.
    """
    vx, ax, grade, rate = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    out = np.empty_like(x)
    out[:, 0] = vx + dt * ax
    drag = 2.0 * c.drag_n_per_mps2 / c.mass_kg * vx * ax * dt
    out[:, 1] = ax + inputs.accel_increment_mps2 - c.gravity_mps2 * np.cos(grade) * dt * rate - drag
    out[:, 2] = grade + dt * rate
    out[:, 3] = rate
    if x.shape[1] == 5:
        out[:, 4] = x[:, 4]
    return out


def longitudinal_measurement(
    x: np.ndarray, *, inputs: LongitudinalInputs, c: ModelConstants
) -> np.ndarray:
    """[vx from the wheel speeds (eq. 2.26), accelerometer ax (specific force, CN 1)] and, with
    the bias state, [.., ax + bias, force model]: the force model (eq. 2.14-2.17 without gravity)
    predicts the road-plane specific force plus the rotating-inertia share of vx_rate."""
    with_bias = x.shape[1] == 5
    z = np.empty((x.shape[0], 3 if with_bias else 2))
    z[:, 0] = x[:, 0]
    vx_rate, grade, g = x[:, 1], x[:, 2], c.gravity_mps2
    # `imu_longitudinal` inlined, its road-plane specific force shared with the force model
    road = vx_rate - inputs.yaw_rate_times_vy + g * np.sin(grade)
    z[:, 1] = road * (1.0 + g * np.cos(grade) * c.pitch_gradient_radpmps2)
    if with_bias:
        z[:, 2] = road + inputs.rotating_mass_ratio * vx_rate
        z[:, 1] += x[:, 4]
    return z


# --- lateral filter (eq. 2.19-2.23, 2.27-2.29, corrected) ---


def tyre_lateral_specific_force(vy, yaw_rate, *, inputs: LateralInputs, c: ModelConstants):
    """Road-plane lateral tyre force over mass, (F_y^f + F_y^r) / m (eq. 2.20-2.21), and the two
    axle forces. Slip angles use max(vx, min_speed)."""
    v = max(inputs.vx_mps, c.min_speed_mps)
    f_front = c.c_front_axle_nprad * (inputs.road_wheel_angle_rad - (vy + c.l_f_m * yaw_rate) / v)
    f_rear = -c.c_rear_axle_nprad * (vy - c.l_r_m * yaw_rate) / v
    return (f_front + f_rear) / c.mass_kg, f_front, f_rear


def _bicycle_entries(*, inputs: LateralInputs, c: ModelConstants) -> tuple[float, ...]:
    """m00, m01, m10, m11, b0, b1 of `bicycle_matrix` as Python floats."""
    v = max(inputs.vx_mps, c.min_speed_mps)
    cf, cr, lf, lr = c.c_front_axle_nprad, c.c_rear_axle_nprad, c.l_f_m, c.l_r_m
    m, izz = c.mass_kg, c.yaw_inertia_kgm2
    # F_f = cf delta - cf vy / v - cf lf r / v ;  F_r = -cr vy / v + cr lr r / v
    delta = inputs.road_wheel_angle_rad
    return (
        -(cf + cr) / (m * v),
        (cr * lr - cf * lf) / (izz * v),
        (cr * lr - cf * lf) / (m * v),
        -(cf * lf * lf + cr * lr * lr) / (izz * v),
        cf * delta / m,
        lf * cf * delta / izz,
    )


def bicycle_matrix(*, inputs: LateralInputs, c: ModelConstants) -> tuple[np.ndarray, np.ndarray]:
    """M, b with [(F_y^f + F_y^r)/m, (l_f F_y^f - l_r F_y^r)/I_zz] = [vy, r] @ M + b: the linear
    tyre model (eq. 2.20-2.21) and the yaw equation (eq. 2.27, bank terms cancel, CN 4)."""
    m00, m01, m10, m11, b0, b1 = _bicycle_entries(inputs=inputs, c=c)
    return np.array([[m00, m01], [m10, m11]]), np.array([b0, b1])


def lateral_linear_system(
    *, inputs: LateralInputs, c: ModelConstants
) -> tuple[np.ndarray, np.ndarray]:
    """W (6 x 7), w (7,): x @ W + w gives the parts of the lateral derivatives that are linear in
    the state (columns 0-5) and the tyre specific force (F_y^f + F_y^r)/m (column 6)."""
    m00, m01, m10, m11, b0, b1 = _bicycle_entries(inputs=inputs, c=c)
    i_eq = c.roll_inertia_eq_kgm2
    # columns: dvy/dt (tyre - r vx, gravity added after), dr/dt, d bank, d bank_rate, d roll,
    # d roll_rate (linear part), tyre specific force; filled entry by entry (runs every step)
    W = np.zeros((6, 7))
    W[0, 0] = W[0, 6] = m00
    W[0, 1] = m01
    W[1, 0] = m10 - inputs.vx_mps
    W[1, 1] = m11
    W[1, 6] = m10
    W[3, 2] = 1.0
    W[4, 5] = -c.roll_stiffness_nmprad / i_eq
    W[5, 4] = 1.0
    W[5, 5] = -c.roll_damping_nmsprad / i_eq
    # state vy = v_rel - h p (bank rotation): the tyres slip on v_rel = vy + h bank_rate
    h = c.bank_height_m
    W[3, 0] = W[3, 6] = h * m00
    W[3, 1] = h * m01
    w = np.array([b0, b1, 0.0, 0.0, 0.0, 0.0, b0])
    return W, w


def lateral_derivatives(x: np.ndarray, *, inputs: LateralInputs, c: ModelConstants):
    """Continuous-time lateral model; returns (xdot, ay_kin, roll_acc).

    dvy/dt = a_y - r vx, a_y = (F_y^f + F_y^r)/m - g cos(grade) sin(bank) (eq. 2.19, 2.22);
    with the bank rotation (`ModelConstants.bank_height_m` h > 0, docs/dual-ukf.md §12) the
    state is vy = v_rel - h p, p = bank rate, v_rel the CG's lateral velocity relative to the
    road (the tyres slip on v_rel = vy + h p, `lateral_linear_system`): the road frame's
    rotation p about its x axis moves the CG, h above the axis, by -h p, so d v_rel / dt has
    + h p' and d vy / dt keeps the form above;
    dr/dt = (l_f F_y^f - l_r F_y^r) / I_zz (eq. 2.27; the bank terms cancel, CN 4);
    bank at a constant rate; roll from eq. 2.23 driven by the specific force along body y of
    `imu_lateral` (with the normal acceleration a_z sin(roll): the roll moment of the normal
    load, 2 g on a 60 deg bank, where eq. 2.23's small-angle form has g; bank acceleration zero).
    """
    W, w = lateral_linear_system(inputs=inputs, c=c)
    return lateral_derivatives_from(x, W=W, w=w, inputs=inputs, c=c)


def lateral_derivatives_from(
    x: np.ndarray, *, W: np.ndarray, w: np.ndarray, inputs: LateralInputs, c: ModelConstants
):
    """`lateral_derivatives` with the linear system already built (once per step)."""
    g_cos = c.gravity_mps2 * math.cos(inputs.grade_rad)
    full = x.dot(W)
    full += w
    xdot = full[:, :6]
    bank, roll = x[:, 2], x[:, 4]
    gravity = np.sin(bank)
    gravity *= g_cos
    xdot[:, 0] -= gravity
    ay_kin = full[:, 6] - gravity
    az_kin = road_normal_accel(
        inputs.vx_mps, x[:, 0], x[:, 1], bank, x[:, 3], inputs.grade_rate_radps
    )
    roll_term = np.sin(roll + bank)
    roll_term *= g_cos
    roll_term += ay_kin * np.cos(roll)
    roll_term += az_kin * np.sin(roll)  # the road-normal acceleration (large banks)
    roll_term *= c.sprung_mass_kg * c.roll_arm_m / c.roll_inertia_eq_kgm2
    xdot[:, 5] += roll_term
    return xdot, ay_kin, xdot[:, 5]


def lateral_substeps(*, dt: float, vx_mps: float, c: ModelConstants) -> int:
    """Heun sub-steps that keep |lambda| dt_sub <= 0.6 for the tyre modes (stiff at low speed)
    and the roll mode (RK2 is stable to 2; its one-step error grows as (lambda dt)^3 / 6)."""
    v = max(vx_mps, c.min_speed_mps)
    lam_vy = (c.c_front_axle_nprad + c.c_rear_axle_nprad) / (c.mass_kg * v)
    lam_r = (c.c_front_axle_nprad * c.l_f_m**2 + c.c_rear_axle_nprad * c.l_r_m**2) / (
        c.yaw_inertia_kgm2 * v
    )
    omega = math.sqrt(c.roll_stiffness_nmprad / c.roll_inertia_eq_kgm2)
    return max(1, math.ceil(dt * max(lam_vy + lam_r, 2.0 * omega) / 0.6))


LinearSystem = tuple[np.ndarray, np.ndarray]


def lateral_process(
    x: np.ndarray,
    *,
    dt: float,
    inputs: LateralInputs,
    c: ModelConstants,
    system: LinearSystem | None = None,
) -> np.ndarray:
    """eq. 2.32 for [vy, r, bank, bank_rate, roll, roll_rate], integrated with Heun's method
    (RK2) instead of the thesis's forward Euler, whose tyre-mode error at 0.02 s is about 15 %
    of the change per step at highway speed. `system`: `lateral_linear_system(inputs, c)` if
    the caller already built it for these inputs."""
    n_sub = lateral_substeps(dt=dt, vx_mps=inputs.vx_mps, c=c)
    h = dt / n_sub
    W, w = system if system is not None else lateral_linear_system(inputs=inputs, c=c)
    out = x
    for _ in range(n_sub):
        k1 = lateral_derivatives_from(out, W=W, w=w, inputs=inputs, c=c)[0]
        k2 = lateral_derivatives_from(out + h * k1, W=W, w=w, inputs=inputs, c=c)[0]
        out = out + (0.5 * h) * (k1 + k2)
    return out


def lateral_measurement(
    x: np.ndarray,
    *,
    inputs: LateralInputs,
    c: ModelConstants,
    system: LinearSystem | None = None,
) -> np.ndarray:
    """[accelerometer ay (specific force), yaw gyro], corrected eq. 2.28-2.29: `imu_lateral` and
    `yaw_gyro` of the model's a_y and roll acceleration, sharing the trigonometry (`system` as
    in `lateral_process`)."""
    W, w = system if system is not None else lateral_linear_system(inputs=inputs, c=c)
    g_cos = c.gravity_mps2 * math.cos(inputs.grade_rad)
    full = x.dot(W[:, 5:])  # only the roll acceleration's linear part and the tyre force
    full += w[5:]
    bank, roll = x[:, 2], x[:, 4]
    sin_bank = np.sin(bank)
    sin_total = np.sin(roll + bank)
    cos_roll = np.cos(roll)
    sin_roll = np.sin(roll)
    ay_kin = full[:, 1] - g_cos * sin_bank
    k = c.sprung_mass_kg * c.roll_arm_m / c.roll_inertia_eq_kgm2
    q_road = (x[:, 1] * sin_bank - inputs.grade_rate_radps) / np.cos(bank)
    az_kin = x[:, 3] * x[:, 0] - q_road * inputs.vx_mps  # road_normal_accel, shared trig
    body_y = ay_kin * cos_roll + az_kin * sin_roll + g_cos * sin_total
    roll_acc = full[:, 0] + k * body_y  # full: columns 5 (roll acceleration) and 6 (a_y) of W
    z = np.empty((x.shape[0], 2))
    z[:, 0] = body_y - c.roll_arm_m * roll_acc
    z[:, 1] = x[:, 1] * cos_roll - q_road * sin_roll
    return z


# --- lumped ablation: no roll state, bank and roll as one angle (the prior work of §2.1) ---


def lumped_process(
    x: np.ndarray, *, dt: float, inputs: LateralInputs, c: ModelConstants
) -> np.ndarray:
    """[vy, r, phi, phi_rate]: the bicycle model with phi = bank + roll taken as road bank
    (Heun steps as in `lateral_process`)."""
    n_sub = lateral_substeps(dt=dt, vx_mps=inputs.vx_mps, c=c)
    h = dt / n_sub
    g_cos = c.gravity_mps2 * math.cos(inputs.grade_rad)
    M, b = bicycle_matrix(inputs=inputs, c=c)

    def derivatives(s: np.ndarray) -> np.ndarray:
        d = np.empty_like(s)
        tyre_yaw = s[:, :2] @ M + b
        d[:, 0] = tyre_yaw[:, 0] - g_cos * np.sin(s[:, 2]) - s[:, 1] * inputs.vx_mps
        d[:, 1] = tyre_yaw[:, 1]
        d[:, 2] = s[:, 3]
        d[:, 3] = 0.0
        return d

    out = x
    for _ in range(n_sub):
        k1 = derivatives(out)
        out = out + (0.5 * h) * (k1 + derivatives(out + h * k1))
    return out


def lumped_measurement(x: np.ndarray, *, inputs: LateralInputs, c: ModelConstants) -> np.ndarray:
    """[ay = a_y + g cos(grade) sin(phi) = tyre force / m, yaw gyro = r]."""
    M, b = bicycle_matrix(inputs=inputs, c=c)
    z = np.empty((x.shape[0], 2))
    z[:, 0] = x[:, :2] @ M[:, 0] + b[0]
    z[:, 1] = x[:, 1]
    return z
