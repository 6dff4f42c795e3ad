"""Rigid-body dynamics of a Pinocchio model as CasADi functions.

The ``pin`` wheel has no ``pinocchio.casadi`` (Pinocchio issue
2759), so :class:`CasadiDynamics` rebuilds the dynamics symbolically (CasADi
``SX``) from the model's own data: ``model.jointPlacements`` (the joint frame in
its parent joint's frame), each joint's axis and ``model.inertias`` (mass,
centre of mass and rotational inertia in the joint frame), ``model.gravity``
and ``model.armature``.

Equations (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, Table 5.1;
Pinocchio's conventions: a spatial motion is ``(v, w)`` linear first, a force
``(f, n)``):

* Recursive Newton-Euler (``rnea``), joint ``i`` with parent ``p(i)``, motion
  subspace ``S_i`` (``(0, axis)`` for a revolute joint, ``(axis, 0)`` for a
  prismatic one) and ``iXp`` the motion transform from the parent's frame::

      v_i = iXp v_p + S_i qd_i
      a_i = iXp a_p + S_i qdd_i + v_i x S_i qd_i,      a_0 = (-g, 0)
      f_i = I_i a_i + v_i x* I_i v_i
      tau_i = S_i^T f_i + armature_i qdd_i,           f_p += pXi* f_i

* ``crba(q) = M(q) = d rnea(q, 0, a) / d a`` (exact: ``rnea`` is affine in ``a``),
* ``nle(q, v) = rnea(q, v, 0) = C(q, v) v + g(q)``, ``gravity(q) = rnea(q, 0, 0)``,
* ``aba(q, v, tau) = M(q)^-1 (tau - nle(q, v))`` (a symbolic linear solve).

Supported joints: revolute about x, y, z or any unit axis (``JointModelRX``,
``RY``, ``RZ``, ``RevoluteUnaligned``), prismatic ones (``PX``, ``PY``,
``PZ``, ``PrismaticUnaligned``) and unbounded revolute ones (URDF
``continuous``: ``RUBX``, ``RUBY``, ``RUBZ``, ``RevoluteUnboundedUnaligned``),
whose configuration is Pinocchio's ``(cos theta, sin theta)``: the functions
take ``q`` with the model's ``nq`` entries and ``v``, ``a``, ``tau`` with
``nv``. Any other joint raises :class:`ModelError`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from safe_brachistochrone.errors import ModelError

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind(joint: pin.JointModel, name: str) -> tuple[str, np.ndarray]:
    """``("revolute" | "prismatic" | "unbounded", unit axis)`` of a supported joint, else
    ModelError (``unbounded``: a revolute joint configured by ``(cos, sin)``)."""
    short = joint.shortname()
    kind = None
    if short in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        kind, axis = "unbounded", np.array(_AXES[short[-1]])
    elif short == "JointModelRevoluteUnboundedUnaligned":
        kind, axis = "unbounded", np.array(joint.extract().axis, dtype=float)
    elif short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        kind, axis = "revolute", np.array(_AXES[short[-1]])
    elif short in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        kind, axis = "prismatic", np.array(_AXES[short[-1]])
    elif short == "JointModelRevoluteUnaligned":
        kind, axis = "revolute", np.array(joint.extract().axis, dtype=float)
    elif short == "JointModelPrismaticUnaligned":
        kind, axis = "prismatic", np.array(joint.extract().axis, dtype=float)
    if kind is None or joint.nq != (2 if kind == "unbounded" else 1) or joint.nv != 1:
        raise ModelError(
            f"joint {name!r} is of type {short}; CasadiDynamics supports only revolute "
            "(RX, RY, RZ, RevoluteUnaligned), unbounded revolute (RUBX, RUBY, RUBZ, "
            "RevoluteUnboundedUnaligned) and prismatic (PX, PY, PZ, PrismaticUnaligned) joints"
        )
    norm = float(np.linalg.norm(axis))
    if not np.isclose(norm, 1.0, atol=1e-12):
        raise ModelError(f"joint {name!r} has a non-unit axis {axis.tolist()} (norm {norm})")
    return kind, axis


def _rotation(axis: np.ndarray, cos: ca.SX, sin: ca.SX) -> ca.SX:
    """Rodrigues: ``R = I + sin(angle) [axis]x + (1 - cos(angle)) [axis]x^2``."""
    k = ca.SX(ca.DM(_skew_np(axis)))
    return ca.SX.eye(3) + sin * k + (1.0 - cos) * (k @ k)


def _skew_np(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class CasadiDynamics:
    """CasADi functions (``casadi.Function``) of a Pinocchio model's dynamics (SI units).

    Each attribute below is a ``casadi.Function`` of SX, numerically evaluable
    with numpy arrays and differentiable.

    Attributes:
        rnea: ``(q, v, a) -> tau``, inverse dynamics, N m (or N for prismatic joints);
            ``q`` has ``nq`` entries (rad, m; ``(cos, sin)`` for an unbounded joint).
        crba: ``q -> M``, joint-space inertia matrix (``nv x nv``, kg m^2).
        nle: ``(q, v) -> C(q, v) v + g(q)``, nonlinear effects, N m.
        gravity: ``q -> g(q)``, generalized gravity, N m.
        aba: ``(q, v, tau) -> qdd``, forward dynamics, rad/s^2.

    Args:
        model: a Pinocchio model with revolute, unbounded revolute and prismatic joints only.

    Raises:
        ModelError: the model has another joint type (the message names the
            joint and its type).
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.nv = int(model.nv)
        self.nq = int(model.nq)
        self._joints = []
        for i in range(1, model.njoints):
            kind, axis = _joint_kind(model.joints[i], model.names[i])
            inertia = model.inertias[i]
            placement = model.jointPlacements[i]
            self._joints.append(
                {
                    "parent": int(model.parents[i]),
                    "kind": kind,
                    "axis": axis,
                    "iv": int(model.joints[i].idx_v),
                    "iq": int(model.joints[i].idx_q),
                    "R0": np.array(placement.rotation),
                    "p0": np.array(placement.translation),
                    "mass": float(inertia.mass),
                    "com": np.array(inertia.lever),
                    "Ic": np.array(inertia.inertia),
                }
            )
        q = ca.SX.sym("q", self.nq)
        v = ca.SX.sym("v", self.nv)
        a = ca.SX.sym("a", self.nv)
        tau = ca.SX.sym("tau", self.nv)
        zero = ca.SX.zeros(self.nv)
        rnea = self.rnea_expr(q, v, a)
        mass_matrix = ca.jacobian(self.rnea_expr(q, zero, a), a)
        nle = self.rnea_expr(q, v, zero)
        gravity = self.rnea_expr(q, zero, zero)
        qdd = ca.solve(mass_matrix, tau - nle)
        self.rnea = ca.Function("rnea", [q, v, a], [rnea], ["q", "v", "a"], ["tau"])
        self.crba = ca.Function("crba", [q], [mass_matrix], ["q"], ["M"])
        self.nle = ca.Function("nle", [q, v], [nle], ["q", "v"], ["nle"])
        self.gravity = ca.Function("gravity", [q], [gravity], ["q"], ["g"])
        self.aba = ca.Function("aba", [q, v, tau], [qdd], ["q", "v", "tau"], ["ddq"])

    def rnea_expr(self, q: ca.SX, v: ca.SX, a: ca.SX) -> ca.SX:
        """The RNEA torque expression ``M(q) a + C(q, v) v + g(q)`` for symbolic inputs."""
        g = np.array(self.model.gravity.linear)
        armature = np.array(self.model.armature)
        n = len(self._joints)
        vel: list = [None] * (n + 1)
        acc: list = [None] * (n + 1)
        vel[0] = (ca.SX.zeros(3), ca.SX.zeros(3))
        acc[0] = (ca.SX(ca.DM(-g)), ca.SX.zeros(3))
        forces: list = [None] * (n + 1)
        rotations: list = [None] * (n + 1)
        translations: list = [None] * (n + 1)
        for i, jt in enumerate(self._joints, start=1):
            k = jt["iv"]
            R, p, s_lin, s_ang = self._joint_transform(jt, q)
            rotations[i], translations[i] = R, p
            vp_lin, vp_ang = vel[jt["parent"]]
            ap_lin, ap_ang = acc[jt["parent"]]
            # Motion transform parent -> child: (R^T (v + w x p), R^T w).
            v_lin = R.T @ (vp_lin + ca.cross(vp_ang, p)) + s_lin * v[k]
            v_ang = R.T @ vp_ang + s_ang * v[k]
            vj_lin, vj_ang = s_lin * v[k], s_ang * v[k]
            # a = iXp a_p + S qdd + v x (S qd); motion cross (w x vj + v x wj, w x wj).
            a_lin = (
                R.T @ (ap_lin + ca.cross(ap_ang, p))
                + s_lin * a[k]
                + ca.cross(v_ang, vj_lin)
                + ca.cross(v_lin, vj_ang)
            )
            a_ang = R.T @ ap_ang + s_ang * a[k] + ca.cross(v_ang, vj_ang)
            vel[i], acc[i] = (v_lin, v_ang), (a_lin, a_ang)
            f_lin, f_ang = self._inertia_times(jt, a_lin, a_ang)
            h_lin, h_ang = self._inertia_times(jt, v_lin, v_ang)
            # v x* h = (w x h_lin, w x h_ang + v x h_lin).
            f_lin = f_lin + ca.cross(v_ang, h_lin)
            f_ang = f_ang + ca.cross(v_ang, h_ang) + ca.cross(v_lin, h_lin)
            forces[i] = [f_lin, f_ang]
        tau = [None] * self.nv
        for i in range(n, 0, -1):
            jt = self._joints[i - 1]
            k = jt["iv"]
            f_lin, f_ang = forces[i]
            s_lin = ca.DM(jt["axis"]) if jt["kind"] == "prismatic" else ca.DM.zeros(3)
            s_ang = ca.DM(jt["axis"]) if jt["kind"] != "prismatic" else ca.DM.zeros(3)
            tau[k] = ca.dot(s_lin, f_lin) + ca.dot(s_ang, f_ang) + armature[k] * a[k]
            parent = jt["parent"]
            if parent > 0:
                R, p = rotations[i], translations[i]
                pf_lin = R @ f_lin
                pf_ang = R @ f_ang + ca.cross(p, pf_lin)
                forces[parent][0] = forces[parent][0] + pf_lin
                forces[parent][1] = forces[parent][1] + pf_ang
        return ca.vertcat(*tau)

    @staticmethod
    def _joint_transform(jt: dict, q: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """``(R, p, S_lin, S_ang)``: the joint frame in its parent's at ``q``, and its motion
        subspace (an unbounded joint's angle given by ``(cos, sin) = q[iq], q[iq + 1]``)."""
        axis = ca.DM(jt["axis"])
        R0 = ca.DM(jt["R0"])
        p0 = ca.DM(jt["p0"])
        j = jt["iq"]
        if jt["kind"] == "prismatic":
            return ca.SX(R0), p0 + R0 @ axis * q[j], ca.SX(axis), ca.SX.zeros(3)
        if jt["kind"] == "unbounded":
            R = R0 @ _rotation(jt["axis"], q[j], q[j + 1])
        else:
            R = R0 @ _rotation(jt["axis"], ca.cos(q[j]), ca.sin(q[j]))
        return R, ca.SX(p0), ca.SX.zeros(3), ca.SX(axis)

    @staticmethod
    def _inertia_times(jt: dict, lin: ca.SX, ang: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Spatial inertia times a motion: ``f = m (v - c x w)``, ``n = Ic w + c x f``."""
        c = ca.DM(jt["com"])
        f = jt["mass"] * (lin - ca.cross(c, ang))
        n = ca.DM(jt["Ic"]) @ ang + ca.cross(c, f)
        return f, n
