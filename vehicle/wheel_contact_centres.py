"""The wheel centres for the contact planes, in C, without a full `mj_kinematics`.

Why (docs/speed.md, "Plant wrapper"): the compiled step placed the planes after a full
`mj_kinematics` (every body, inertial frame, geom and site: 1.1-1.6 us a physics step), and
`mj_step1` then runs its own. The planes need only the wheel bodies' `xpos`. `wheel_centres`
computes the bodies on the paths from the world to the wheels (chassis, uprights, knuckles,
wheels: 11 of the sedan's 16) with MuJoCo 4's body pass (`mj_kinematics1`: the free joint's
position and normalised quaternion; for the others the parent frame times `body_pos` /
`body_quat`, then each joint's axis and anchor, slide `xpos += axis (q - q0)`, hinge and ball
rotations about the anchor, `mju_normalize4`, `mju_quat2Mat`), calling MuJoCo's own exported
`mju_*` routines (their addresses from the loaded libmujoco) for every rounding-sensitive
product, so the centres are `mj_kinematics`'s `xpos` to the last bit
(tests/test_wheel_contact_centres.py checks equality on random states). Leaves skip what
nothing reads: the orientation of a wheel body (its spin hinge sits at the body origin, so it
does not move `xpos`) is not formed.
`mj_step1` still runs the full kinematics for the step itself; only the extra pass is gone.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

CENTRES_SOURCE = r"""
#include <mujoco/mujoco.h>

typedef void (*vec3_fn)(double *, const double *, const double *);
typedef double (*norm4_fn)(double *);
typedef void (*q2m_fn)(double *, const double *);
typedef void (*aa2q_fn)(double *, const double *, double);

typedef struct {
    const mjModel *m; const mjData *d;
    vec3_fn mul_mat_vec3, mul_quat, rot_vec_quat;  /* (res, a, b): mju_mulMatVec3(res, mat,
                                                      vec), mju_mulQuat, mju_rotVecQuat(res,
                                                      vec, quat) */
    norm4_fn normalize4; q2m_fn quat2mat; aa2q_fn axis_angle2quat;
    const int *nodes, *frame;  /* bodies parents first; frame: children read its quat/mat */
    int nnode, pad;
    double *pos, *quat, *mat;  /* per body id (nbody x 3, 4, 9); body 0 the world frame */
} CentreArgs;

int centre_struct_size(void) { return (int)sizeof(CentreArgs); }

/* mj_kinematics1's body pass for the listed bodies: pos (= mjData.xpos), and for frame
   bodies quat and mat (= xquat, xmat). */
void wheel_centres(CentreArgs *a) {
    const mjModel *m = a->m;
    const mjData *d = a->d;
    for (int k = 0; k < a->nnode; ++k) {
        int i = a->nodes[k], frame = a->frame[k];
        double *pos = a->pos + 3 * i, *quat = a->quat + 4 * i;
        int jntadr = m->body_jntadr[i], jntnum = m->body_jntnum[i];
        if (jntnum == 1 && m->jnt_type[jntadr] == mjJNT_FREE) {
            const double *q = d->qpos + m->jnt_qposadr[jntadr];
            pos[0] = q[0]; pos[1] = q[1]; pos[2] = q[2];
            quat[0] = q[3]; quat[1] = q[4]; quat[2] = q[5]; quat[3] = q[6];
            a->normalize4(quat);
        } else {
            int pid = m->body_parentid[i];
            const double *bodypos, *bodyquat;
            double mq[4];
            if (m->body_mocapid[i] >= 0) {
                bodypos = d->mocap_pos + 3 * m->body_mocapid[i];
                const double *q = d->mocap_quat + 4 * m->body_mocapid[i];
                mq[0] = q[0]; mq[1] = q[1]; mq[2] = q[2]; mq[3] = q[3];
                a->normalize4(mq);
                bodyquat = mq;
            } else {
                bodypos = m->body_pos + 3 * i;
                bodyquat = m->body_quat + 4 * i;
            }
            if (pid) {
                double v[3];
                a->mul_mat_vec3(v, a->mat + 9 * pid, bodypos);
                const double *pp = a->pos + 3 * pid;
                pos[0] = v[0] + pp[0]; pos[1] = v[1] + pp[1]; pos[2] = v[2] + pp[2];
                a->mul_quat(quat, a->quat + 4 * pid, bodyquat);
            } else {
                pos[0] = bodypos[0]; pos[1] = bodypos[1]; pos[2] = bodypos[2];
                quat[0] = bodyquat[0]; quat[1] = bodyquat[1];
                quat[2] = bodyquat[2]; quat[3] = bodyquat[3];
            }
            for (int j = 0; j < jntnum; ++j) {
                int jid = jntadr + j, qadr = m->jnt_qposadr[jid], type = m->jnt_type[jid];
                const double *jpos = m->jnt_pos + 3 * jid;
                int centred = jpos[0] == 0.0 && jpos[1] == 0.0 && jpos[2] == 0.0;
                if (type != mjJNT_SLIDE && centred && !frame && j == jntnum - 1)
                    break;  /* a last rotation about the body origin: xpos as is, xquat unread */
                double axis[3], anchor[3];
                a->rot_vec_quat(axis, m->jnt_axis + 3 * jid, quat);
                a->rot_vec_quat(anchor, jpos, quat);
                anchor[0] += pos[0]; anchor[1] += pos[1]; anchor[2] += pos[2];
                if (type == mjJNT_SLIDE) {
                    double s = d->qpos[qadr] - m->qpos0[qadr];
                    pos[0] += axis[0] * s; pos[1] += axis[1] * s; pos[2] += axis[2] * s;
                } else {
                    double qloc[4], q0[4] = {quat[0], quat[1], quat[2], quat[3]}, v[3];
                    if (type == mjJNT_BALL) {
                        const double *q = d->qpos + qadr;
                        qloc[0] = q[0]; qloc[1] = q[1]; qloc[2] = q[2]; qloc[3] = q[3];
                        a->normalize4(qloc);
                    } else {
                        a->axis_angle2quat(qloc, m->jnt_axis + 3 * jid,
                                           d->qpos[qadr] - m->qpos0[qadr]);
                    }
                    a->mul_quat(quat, q0, qloc);
                    a->rot_vec_quat(v, jpos, quat);
                    pos[0] = anchor[0] - v[0]; pos[1] = anchor[1] - v[1];
                    pos[2] = anchor[2] - v[2];
                }
            }
        }
        if (frame) {
            a->normalize4(quat);
            a->quat2mat(a->mat + 9 * i, quat);
        }
    }
}
"""

_P = ctypes.c_void_p
_MJU = ("mju_mulMatVec3", "mju_mulQuat", "mju_rotVecQuat", "mju_normalize4", "mju_quat2Mat")
_MJU += ("mju_axisAngle2Quat",)


class CentreArgs(ctypes.Structure):
    """Mirror of the C `CentreArgs`."""

    _fields_ = (
        [
            (name, _P)
            for name in (
                "m",
                "d",
                "mul_mat_vec3",
                "mul_quat",
                "rot_vec_quat",
                "normalize4",
                "quat2mat",
                "axis_angle2quat",
                "nodes",
                "frame",
            )
        ]
        + [("nnode", ctypes.c_int), ("pad", ctypes.c_int)]
        + [(name, _P) for name in ("pos", "quat", "mat")]
    )


def mju_addresses(libmujoco: ctypes.CDLL) -> tuple[int, ...]:
    """The addresses of the `mju_*` routines `wheel_centres` calls, in `CentreArgs` order."""
    return tuple(ctypes.cast(getattr(libmujoco, name), _P).value for name in _MJU)


def path_bodies(model: mujoco.MjModel, bodies) -> tuple[list[int], list[int]]:
    """The bodies on the paths from the world to `bodies`, parents first (MuJoCo numbers a
    parent before its children), and for each whether a listed child reads its frame: a
    child reads its parent's rotation matrix when its `body_pos` is not zero, and its
    quaternion when the child has a joint `wheel_centres` evaluates (a slide, or a rotation
    not about the body origin, or not its last) or is itself read as a frame. The wheels'
    spin hinges and the knuckles' steering hinges turn about the body origins: they move no
    centre, so only the chassis frame is formed."""
    needed: set[int] = set()
    for b in bodies:
        b = int(b)
        while b > 0 and b not in needed:
            needed.add(b)
            b = int(model.body_parentid[b])
    nodes = sorted(needed)
    frame = dict.fromkeys(nodes, 0)
    for b in reversed(nodes):  # children before parents
        parent = int(model.body_parentid[b])
        if parent == 0:
            continue
        adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        free = num == 1 and model.jnt_type[adr] == mujoco.mjtJoint.mjJNT_FREE
        if free:
            continue  # its pose comes from qpos alone
        evaluated = any(
            not (
                j == num - 1
                and model.jnt_type[adr + j] != mujoco.mjtJoint.mjJNT_SLIDE
                and not np.any(model.jnt_pos[adr + j])
                and not frame[b]
            )
            for j in range(num)
        )
        if evaluated or frame[b] or np.any(model.body_pos[b]) or model.body_mocapid[b] >= 0:
            frame[parent] = 1
    return nodes, [frame[b] for b in nodes]


class WheelCentres:
    """`wheel_centres` bound to one model/data and its wheel bodies; `pos` (nbody x 3) holds
    the computed body positions (the wheel rows are the centres) after each call."""

    def __init__(self, *, model: mujoco.MjModel, data: mujoco.MjData, bodies, lib, mju) -> None:
        nodes, frame = path_bodies(model, bodies)
        self.nodes = np.array(nodes, dtype=np.int32)
        self.frame = np.array(frame, dtype=np.int32)
        n = model.nbody
        self.pos = np.zeros((n, 3))
        self.quat = np.zeros((n, 4))
        self.quat[:, 0] = 1.0
        self.mat = np.zeros((n, 9))
        self.mat[:, [0, 4, 8]] = 1.0  # the world frame (row 0) stays the identity
        self.args = CentreArgs(
            m=model._address,
            d=data._address,
            nodes=self.nodes.ctypes.data,
            frame=self.frame.ctypes.data,
            nnode=len(nodes),
            pos=self.pos.ctypes.data,
            quat=self.quat.ctypes.data,
            mat=self.mat.ctypes.data,
        )
        for (name, _), address in zip(CentreArgs._fields_[2:8], mju, strict=True):
            setattr(self.args, name, address)
        self._keep = (model, data)
        self._fn, self._pointer = lib.wheel_centres, ctypes.byref(self.args)

    def __call__(self) -> np.ndarray:
        """Compute the path bodies' positions from the current `qpos`; returns `pos`."""
        self._fn(self._pointer)
        return self.pos


def declare(lib) -> None:
    """Set the ctypes signatures of `wheel_centres` in a loaded kernel library."""
    lib.wheel_centres.argtypes = [ctypes.POINTER(CentreArgs)]
    lib.wheel_centres.restype = None
    lib.centre_struct_size.restype = ctypes.c_int
    if lib.centre_struct_size() != ctypes.sizeof(CentreArgs):
        raise RuntimeError("wheel centre kernel: ctypes mirror does not match the C layout")


__all__ = [
    "CENTRES_SOURCE",
    "CentreArgs",
    "WheelCentres",
    "declare",
    "mju_addresses",
    "path_bodies",
]
