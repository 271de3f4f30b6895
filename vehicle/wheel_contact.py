"""Wheel-road contact on the analytic road: one plane per wheel, placed every physics step.

Each wheel's sphere collides only with its own plane geom (contype/conaffinity bits), carried
by a mocap body. Before every collision pass the plane is put at the foot point of the wheel
centre on the exact surface (`world.road_contact.foot_points`) with the surface normal there,
so the contact MuJoCo computes (sphere against plane: no edges, no hulls) is at the analytic
road point, with the analytic normal, whatever the road. Cost: four geoms and four foot-point
solves per step (1-3 Gauss-Newton iterations warm-started), independent of road length and
twist. Design, the measurements against the tiling and the alternatives: docs/roads.md.

`WheelContacts.place` is the reference (numpy) and the `MJDRIVE_NO_NATIVE=1` path; the
compiled plant loop places the planes in C (`vehicle.wheel_contact_native`), and
`WheelContacts` also calls that C for the placements done outside the loop (settling).
"""

from __future__ import annotations

import ctypes
import math
import warnings

import mujoco
import numpy as np
from dm_control import mjcf

from mjdrive.models.sedan_mjcf import CORNER_PREFIX
from mjdrive.vehicle.bus import WHEEL_ORDER
from mjdrive.vehicle.wheel_contact_native import ContactArgs
from mjdrive.world.road_contact import foot_points, plane_quaternion
from mjdrive.world.road_pack import PackedRoad, pack_road

PLANE_GROUP = 3  # with the tire collision spheres
_PREFIXES = [CORNER_PREFIX[w] for w in WHEEL_ORDER]


def plane_body_name(prefix: str) -> str:
    return f"road_contact_{prefix}"


def add_contact_planes(root: mjcf.RootElement, *, friction: float = 1.0) -> None:
    """Add the four mocap contact planes to a sedan's MJCF and pair each tire with its own.

    Tire `i` gets contype 1 | 2 << i (bit 1 keeps whatever else it collided with), plane `i`
    contype 0 and conaffinity 2 << i: a tire touches its own plane only, a plane nothing else.
    """
    for i, p in enumerate(_PREFIXES):
        tire = root.find("geom", f"tire_{p}")
        if tire is None:
            raise ValueError(f"MJCF has no geom 'tire_{p}' (build it with models.sedan_mjcf)")
        bit = 2 << i
        tire.contype = int(tire.contype if tire.contype is not None else 1) | bit
        body = root.worldbody.add("body", name=plane_body_name(p), mocap=True)
        body.add(
            "geom",
            name=f"road_plane_{p}",
            type="plane",
            size=(0.6, 0.4, 0.05),
            contype=0,
            conaffinity=bit,
            group=PLANE_GROUP,
            friction=(friction, 0.005, 0.0001),
            rgba=(0.3, 0.6, 0.9, 0.3),
        )


def road_args(pk: PackedRoad) -> ContactArgs:
    """The road part of the C `ContactArgs` (no wheels yet) for a packed road (`pk` must
    outlive it: the struct points into its arrays)."""
    args = ContactArgs(
        knots=pk.knots.ctypes.data,
        ktrig=pk.heading_trig.ctypes.data if len(pk.heading_trig) == len(pk.knots) else None,
        elev=pk.elevation.ctypes.data,
        sup=pk.superelevation.ctypes.data,
        gl=pk.quadrature.ctypes.data,
        nk=len(pk.knots),
        ne=len(pk.elevation),
        ns=len(pk.superelevation),
        cfl=pk.cross_left.ctypes.data,
        cfr=pk.cross_right.ctypes.data,
        spieces=pk.shape_pieces.ctypes.data,
        sgroups=pk.shape_groups.ctypes.data,
        srows=pk.shape_rows.ctypes.data,
        ncl=len(pk.cross_left),
        ncr=len(pk.cross_right),
        nsp=pk.shape_count,
        lateral=int(pk.lateral),
        cs=pk.creases_s.ctypes.data if len(pk.creases_s) else None,
        ct=pk.creases_t.ctypes.data if len(pk.creases_t) else None,
        ncs=len(pk.creases_s),
        nct=len(pk.creases_t),
    )
    if pk.lane_heights:
        for name, table in zip(
            ("lhp", "lhm", "lho", "lhs", "lhl", "lhw", "lhh", "lhb"), pk.lane_heights, strict=True
        ):
            setattr(args, name, table.ctypes.data)
        args.nlh = len(pk.lane_heights[0])
        args.nlhb = len(pk.lane_heights[-1])
    return args


class WheelContacts:
    """The planes of one plant: state (s, t per wheel), placement, and error bookkeeping.

    `native` is the compiled kernel library (or None); with it `place` runs in C. `failures`
    counts foot-point solves that did not converge (each is also warned about once).
    """

    def __init__(self, *, model: mujoco.MjModel, data: mujoco.MjData, road, lib=None) -> None:
        self.model, self.data, self.road = model, data, road
        bodies = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{p}") for p in _PREFIXES
        ]
        planes = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, plane_body_name(p))
            for p in _PREFIXES
        ]
        if min(bodies) < 0 or min(planes) < 0:
            raise ValueError("model lacks the wheel bodies or contact planes (add_contact_planes)")
        self.wheel_bodies = np.array(bodies, dtype=np.int32)
        self.mocap = np.array([model.body_mocapid[b] for b in planes], dtype=np.int32)
        self.s_m = np.zeros(4)
        self.t_m = np.zeros(4)
        self.position = np.zeros((4, 3))
        self.normal = np.zeros((4, 3))
        self.iterations = np.zeros(4, dtype=np.int32)
        self._failures_py = 0
        self._counts_py = np.zeros(3)  # Python-path solves, their iterations, crease feet
        self._warned = False
        self._lib = lib
        self.args = None
        packed = pack_road(road) if lib is not None else None
        if lib is not None and packed is None:
            warnings.warn(
                f"road contact: road '{road.name}' has surface features the compiled evaluator "
                "does not reproduce (a Road subclass); the contact planes (and so the whole "
                "plant step) run in Python (plant path 'compiled-tire')",
                RuntimeWarning,
                stacklevel=2,
            )
        if packed is not None:
            self._packed = pk = packed
            self._frame_cache = np.full((4, 11), np.nan)  # each wheel's last road frame
            self._trig_cache = np.full(7, np.nan)  # the last grade and bank and their trig
            self.args = road_args(pk)
            for name, value in (
                ("nwheel", 4),
                ("s", self.s_m.ctypes.data),
                ("t", self.t_m.ctypes.data),
                ("pos", self.position.ctypes.data),
                ("normal", self.normal.ctypes.data),
                ("iterations", self.iterations.ctypes.data),
                ("body", self.wheel_bodies.ctypes.data),
                ("mocap", self.mocap.ctypes.data),
                ("cache", self._frame_cache.ctypes.data),
                ("trig", self._trig_cache.ctypes.data),
            ):
                setattr(self.args, name, value)
            self._call = (
                lib.contact_place,
                ctypes.byref(self.args),
                data.xpos.ctypes.data,
                data.mocap_pos.ctypes.data,
                data.mocap_quat.ctypes.data,
            )

    @property
    def native(self) -> bool:
        return self.args is not None

    @property
    def failures(self) -> int:
        """Foot-point solves so far that did not converge (C and Python paths)."""
        return self._failures_py + (self.args.failures if self.args is not None else 0)

    @property
    def counts(self) -> tuple[int, int, int]:
        """(solves, iterations they took, solves that ended on a crease) so far, both paths."""
        c = self._counts_py.copy()
        if self.args is not None:
            c += (self.args.solves, self.args.iterated, self.args.on_crease)
        return int(c[0]), int(c[1]), int(c[2])

    def reset(self, station_m: float) -> None:
        """Start the solves afresh after the car was moved (from a horizontal projection of
        each wheel centre near `station_m`), then place the planes."""
        mujoco.mj_kinematics(self.model, self.data)
        for w, body in enumerate(self.wheel_bodies):
            x, y = self.data.xpos[body, :2]
            fp = self.road.project(float(x), float(y), s_guess=station_m)
            self.s_m[w], self.t_m[w] = fp.s_m, fp.t_m
        self.place(kinematics=False)

    def place(self, *, kinematics: bool = True) -> None:
        """Put each plane at its wheel's foot point (after `mj_kinematics` unless told not)."""
        if kinematics:
            mujoco.mj_kinematics(self.model, self.data)
        if self.args is not None:
            fn, *args = self._call
            fn(*args)
        else:
            self.place_python()
        self.check()

    def place_python(self) -> None:
        """The reference placement (numpy), from the current `xpos`."""
        d = self.data
        fp = foot_points(self.road, d.xpos[self.wheel_bodies], self.s_m, self.t_m)
        self.s_m[:], self.t_m[:] = fp.s_m, fp.t_m
        self.position[:] = fp.position
        self.normal[:] = fp.normal
        self.iterations[:] = np.where(fp.converged, fp.iterations, -fp.iterations)
        self._failures_py += int(np.sum(~fp.converged))
        self._counts_py += (len(fp.iterations), np.sum(fp.iterations), np.sum(fp.on_crease))
        d.mocap_pos[self.mocap] = fp.position
        d.mocap_quat[self.mocap] = plane_quaternion(fp.normal)

    def check(self) -> None:
        """Warn once if any foot-point solve so far did not converge."""
        if self.failures and not self._warned:
            self._warned = True
            warnings.warn(
                f"road contact: {self.failures} foot-point solve(s) on road "
                f"'{self.road.name}' did not converge (wheel iterations {self.iterations})",
                RuntimeWarning,
                stacklevel=3,
            )


def contact_errors(model: mujoco.MjModel, data: mujoco.MjData, road, index) -> np.ndarray:
    """(k, 3) rows (wheel, height error m, normal error rad) for the current tire contacts.

    Height: the contact surface (the plane geom a tire touches) against the analytic road, at
    the horizontal position of MuJoCo's contact point; normal: the contact frame's normal
    against the analytic surface normal there (`Road.project`, `Road.point`).
    """
    rows = []
    for i in range(data.ncon):
        con = data.contact[i]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        w1, w2 = index.geom_to_wheel[g1], index.geom_to_wheel[g2]
        if max(w1, w2) < 0:
            continue
        wheel, other = (w1, g2) if w1 >= 0 else (w2, g1)
        normal = con.frame[:3] * (-1.0 if w1 >= 0 else 1.0)  # away from the road
        x, y = float(con.pos[0]), float(con.pos[1])
        pn_ = data.geom_xmat[other].reshape(3, 3)[:, 2]
        p0 = data.geom_xpos[other]
        z_plane = p0[2] - (pn_[0] * (x - p0[0]) + pn_[1] * (y - p0[1])) / pn_[2]
        fp = road.project(x, y, s_guess=None)
        exact = road.point(fp.s_m, fp.t_m)
        ang = math.acos(min(1.0, abs(float(normal @ exact.normal))))
        rows.append((float(wheel), abs(z_plane - exact.z_m), ang))
    return np.array(rows).reshape(-1, 3)
