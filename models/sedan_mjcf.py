"""Build the sedan's MJCF from its `VehicleParams` with `dm_control.mjcf`.

The car is a sprung body on a free joint with four corners. Each corner is an upright on a
suspension slide joint, a steering hinge (front only) and a wheel spin hinge carrying a sphere
collision geom of the loaded radius. Design choices (derivations in `docs/plant.md`):

- Body frame: origin on the ground under the total-vehicle CG at static ride height, ISO axes.
- Roll centre: each slide axis is tilted outward at the top by gamma = atan(h_rc / (t / 2)), so the
  line through the contact patch perpendicular to the slide meets the centre line at h_rc.
  Spring, damper, anti-roll bar and bump-stop rates along the slide are the wheel rates times
  cos(gamma)^2, which makes the roll stiffness exactly k_phi of eq. 2.23.
- Springs are preloaded (springref) so the static corner loads sit at q = 0; bump stops are
  the slides' soft joint limits at +-travel (`bump_stop_timeconst_s`).
- Anti-roll bars are fixed tendons (q_left - q_right) with stiffness k_arb cos(gamma)^2 / t^2.
- Wheel-road contacts are frictionless (condim 1, priority over the road's geoms): the explicit
  tire model of `vehicle.tire` is the only tangential force.

`write_model_files()` regenerates the committed `models/sedan/sedan.xml` and `scene.xml`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dm_control import mjcf

from mjdrive.models.params import GRAVITY_MPS2, VehicleParams, load_vehicle

# The corners in the bus's order (`vehicle.bus.WHEEL_ORDER`, which `models/` may not import;
# tests/test_mjcf.py checks the two agree).
WHEEL_ORDER = ("front_left", "front_right", "rear_left", "rear_right")

MODEL_DIR = Path(__file__).resolve().parent / "sedan"
PHYSICS_STEP_S = 0.002
WHEEL_MASS_KG = 22.0  # tire + rim; the rest of the unsprung corner mass is the upright and brake
CONTACT_SOLREF = (0.006, 1.0)  # stiff normal contact: tire vertical compliance is in the wheel rate
CORNER_PREFIX = {"front_left": "fl", "front_right": "fr", "rear_left": "rl", "rear_right": "rr"}


@dataclass(frozen=True, slots=True)
class CornerGeometry:
    """Static geometry of one corner in the body frame."""

    name: str
    x_m: float
    y_m: float
    front: bool
    axis: tuple[float, float, float]  # slide axis (unit), tilted for the roll centre
    static_load_n: float  # corner normal load at rest on a level road


def slide_tilt_rad(params: VehicleParams, *, front: bool) -> float:
    """gamma = atan(h_rc / (t / 2)): the slide tilt that puts the roll centre at h_rc."""
    track = params.chassis.track_front_m if front else params.chassis.track_rear_m
    return math.atan2(params.chassis.roll_centre_height_m, 0.5 * track)


def corner_geometry(params: VehicleParams) -> tuple[CornerGeometry, ...]:
    """The four corners in `WHEEL_ORDER`."""
    c = params.chassis
    weight = c.mass_kg * GRAVITY_MPS2
    corners = []
    for name in WHEEL_ORDER:
        front = name.startswith("front")
        side = 1.0 if name.endswith("left") else -1.0
        track = c.track_front_m if front else c.track_rear_m
        gamma = slide_tilt_rad(params, front=front)
        axle_share = (
            c.cg_to_rear_axle_m / c.wheelbase_m if front else c.cg_to_front_axle_m / c.wheelbase_m
        )
        corners.append(
            CornerGeometry(
                name=name,
                x_m=c.cg_to_front_axle_m if front else -c.cg_to_rear_axle_m,
                y_m=side * 0.5 * track,
                front=front,
                axis=(0.0, side * math.sin(gamma), math.cos(gamma)),
                static_load_n=0.5 * weight * axle_share,
            )
        )
    return tuple(corners)


def sprung_cg_m(params: VehicleParams) -> np.ndarray:
    """Sprung-mass CG in the body frame, from the total CG and the unsprung masses at the axles."""
    c = params.chassis
    mu = c.unsprung_mass_per_corner_kg
    x = 2.0 * mu * (c.cg_to_rear_axle_m - c.cg_to_front_axle_m) / c.sprung_mass_kg
    z = (c.mass_kg * c.cg_height_m - 4.0 * mu * params.tire.radius_m) / c.sprung_mass_kg
    return np.array([x, 0.0, z])


def bump_stop_timeconst_s(params: VehicleParams) -> float:
    """Bump stops are the slide joints' soft limits at +-travel. MuJoCo's limit acts as a spring
    of 1 / (d^2 tc^2) per unit mass (critically damped, d = 0.95 the default impedance); on the
    unsprung mass that is the parameter set's bump-stop rate when tc = 1 / (d sqrt(k / m_u))."""
    rate = params.suspension.bump_stop_rate_npm
    tc = 1.0 / (0.95 * math.sqrt(rate / params.chassis.unsprung_mass_per_corner_kg))
    return max(tc, 2.0 * PHYSICS_STEP_S)


def _sprung_yaw_inertia(params: VehicleParams) -> float:
    c = params.chassis
    x_s = sprung_cg_m(params)[0]
    unsprung = sum(
        c.unsprung_mass_per_corner_kg * (k.x_m**2 + k.y_m**2) for k in corner_geometry(params)
    )
    value = c.yaw_inertia_kgm2 - unsprung - c.sprung_mass_kg * x_s**2
    if value <= 0.0:
        raise ValueError("chassis.yaw_inertia_kgm2 is smaller than the unsprung masses' share")
    return value


def build_sedan(params: VehicleParams) -> mjcf.RootElement:
    """The car alone (no ground), with its free joint; timestep `PHYSICS_STEP_S`."""
    c, s, t = params.chassis, params.suspension, params.tire
    root = mjcf.RootElement(model=params.name)
    root.compiler.angle = "radian"
    root.option.timestep = PHYSICS_STEP_S
    root.option.integrator = "implicitfast"
    visual = root.default.add("default", dclass="sedan_visual")
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 1
    root.asset.add("material", name="paint", rgba=(0.55, 0.08, 0.08, 1.0))
    root.asset.add("material", name="rubber", rgba=(0.08, 0.08, 0.08, 1.0))

    body = root.worldbody.add("body", name="chassis", pos=(0.0, 0.0, 0.0))
    body.add("freejoint", name="root")
    cg = sprung_cg_m(params)
    body.add(
        "inertial",
        pos=cg,
        mass=c.sprung_mass_kg,
        diaginertia=(c.roll_inertia_kgm2, c.pitch_inertia_kgm2, _sprung_yaw_inertia(params)),
    )
    length = c.wheelbase_m + 1.9
    body.add(
        "geom",
        name="body_shell",
        dclass="sedan_visual",
        type="box",
        size=(0.5 * length, 0.5 * c.track_front_m + 0.08, 0.32),
        pos=(0.5 * (c.cg_to_front_axle_m - c.cg_to_rear_axle_m) + 0.1, 0.0, t.radius_m + 0.28),
        material="paint",
        mass=0.0,
    )
    body.add("site", name="imu", pos=cg, size=(0.03,))
    wheel_radius = t.radius_m
    upright_mass = c.unsprung_mass_per_corner_kg - WHEEL_MASS_KG
    knuckle_mass = 2.0
    for corner in corner_geometry(params):
        p = CORNER_PREFIX[corner.name]
        gamma = slide_tilt_rad(params, front=corner.front)
        rate = (s.spring_rate_front_npm if corner.front else s.spring_rate_rear_npm) * math.cos(
            gamma
        ) ** 2
        damp = (s.damper_front_nspm if corner.front else s.damper_rear_nspm) * math.cos(gamma) ** 2
        preload = (corner.static_load_n - c.unsprung_mass_per_corner_kg * GRAVITY_MPS2) * math.cos(
            gamma
        )
        upright = body.add("body", name=f"upright_{p}", pos=(corner.x_m, corner.y_m, wheel_radius))
        upright.add(
            "joint",
            name=f"susp_{p}",
            type="slide",
            axis=corner.axis,
            stiffness=rate,
            springref=-preload / rate,
            damping=damp,
            range=(-s.travel_m, s.travel_m),
            limited=True,
            solreflimit=(bump_stop_timeconst_s(params), 1.0),
            armature=0.0,
        )
        mass = upright_mass - (knuckle_mass if corner.front else 0.0)
        upright.add("inertial", pos=(0, 0, 0), mass=mass, diaginertia=(0.4, 0.4, 0.4))
        carrier = upright
        if corner.front:
            carrier = upright.add("body", name=f"knuckle_{p}")
            carrier.add(
                "joint",
                name=f"steer_{p}",
                type="hinge",
                axis=(0, 0, 1),
                damping=2.0,
                range=(-0.8, 0.8),
                limited=True,
            )
            carrier.add(
                "inertial", pos=(0, 0, 0), mass=knuckle_mass, diaginertia=(0.05, 0.05, 0.05)
            )
        carrier.add("site", name=f"patch_{p}", pos=(0.0, 0.0, -wheel_radius), size=(0.02,))
        root.sensor.add("velocimeter", name=f"patch_vel_{p}", site=f"patch_{p}")
        wheel = carrier.add("body", name=f"wheel_{p}")
        # Brakes and rolling resistance act as friction loss on this joint (set every step);
        # a near-hard friction constraint so that a braked wheel does not creep.
        wheel.add(
            "joint",
            name=f"spin_{p}",
            type="hinge",
            axis=(0, 1, 0),
            solreffriction=(2.0 * PHYSICS_STEP_S, 1.0),
            solimpfriction=(0.999, 0.9999, 0.001, 0.5, 2.0),
        )
        wheel.add(
            "inertial",
            pos=(0, 0, 0),
            mass=WHEEL_MASS_KG,
            diaginertia=(
                0.6 * t.wheel_inertia_kgm2,
                t.wheel_inertia_kgm2,
                0.6 * t.wheel_inertia_kgm2,
            ),
        )
        wheel.add(
            "geom",
            name=f"tire_{p}",
            type="sphere",
            size=(wheel_radius,),
            contype=1,
            conaffinity=0,
            condim=1,
            priority=2,
            solref=CONTACT_SOLREF,
            mass=0.0,
            rgba=(0, 0, 0, 0),
            group=3,
        )
        wheel.add("site", name=f"touch_{p}", size=(wheel_radius + 0.1,), rgba=(0, 0, 0, 0), group=4)
        wheel.add(
            "geom",
            name=f"tire_visual_{p}",
            dclass="sedan_visual",
            type="cylinder",
            size=(wheel_radius, 0.11),
            quat=(math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0),
            material="rubber",
            mass=0.0,
        )
        wheel.add(
            "geom",
            name=f"hub_{p}",
            dclass="sedan_visual",
            type="box",
            size=(0.18, 0.115, 0.04),
            rgba=(0.7, 0.7, 0.7, 1),
            mass=0.0,
        )
        if corner.front:
            root.actuator.add(
                "position",
                name=f"steer_{p}",
                joint=f"steer_{p}",
                kp=4000.0,
                kv=120.0,
                ctrlrange=(-0.8, 0.8),
                ctrllimited=True,
            )
    for p in CORNER_PREFIX.values():
        root.sensor.add("touch", name=f"load_{p}", site=f"touch_{p}")
    for axle, t_m, k_arb in (
        ("f", c.track_front_m, s.anti_roll_front_nmprad),
        ("r", c.track_rear_m, s.anti_roll_rear_nmprad),
    ):
        gamma = math.atan2(c.roll_centre_height_m, 0.5 * t_m)
        tendon = root.tendon.add(
            "fixed", name=f"anti_roll_{axle}", stiffness=k_arb * math.cos(gamma) ** 2 / t_m**2
        )
        tendon.add("joint", joint=f"susp_{axle}l", coef=1.0)
        tendon.add("joint", joint=f"susp_{axle}r", coef=-1.0)
    return root


def sedan_xml(params: VehicleParams) -> str:
    """The model file's text, deterministic (no asset hashes)."""
    return build_sedan(params).to_xml_string(precision=8, zero_threshold=1e-12)


def scene_xml(model_file: str = "sedan.xml") -> str:
    """A menagerie-style scene: includes the model file and adds a ground plane and a light."""
    return (
        '<mujoco model="sedan scene">\n'
        f'  <include file="{model_file}"/>\n'
        '  <statistic center="0 0 0.6" extent="4"/>\n'
        "  <worldbody>\n"
        '    <light pos="0 0 6" dir="0 0 -1" directional="true"/>\n'
        '    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.4 0.4 0.4 1" '
        'contype="1" conaffinity="1"/>\n'
        "  </worldbody>\n"
        "</mujoco>\n"
    )


def write_model_files(params: VehicleParams | None = None, folder: Path = MODEL_DIR) -> None:
    """Regenerate the committed `sedan.xml` and `scene.xml` from `params.toml`."""
    params = params or load_vehicle("sedan")
    (folder / "sedan.xml").write_text(sedan_xml(params))
    (folder / "scene.xml").write_text(scene_xml())


if __name__ == "__main__":
    write_model_files()
