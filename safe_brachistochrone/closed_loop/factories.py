"""The stiffness law (Section IV) and the C-force (Section III) of a closed-loop run, by enum.

:func:`make_law` and :func:`make_force` set up the object named by a
:class:`~safe_brachistochrone.control.laws.Law` or
:class:`~cforce.forces.method.Method` (or its name as text)
from the gains of :class:`~safe_brachistochrone.closed_loop.config.LawConfig`
and :class:`~safe_brachistochrone.closed_loop.config.ForceConfig`.
"""

from __future__ import annotations

import numpy as np

from cforce.forces import COGCForce, MDCForce, PDCForce, StaticCForce
from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.config import ForceConfig, LawConfig, TaskConfig
from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    Law,
    MaxStiffness,
    MinStiffness,
    VelocityVST,
)
from safe_brachistochrone.control.mpc_arm import MPCArmLaw
from safe_brachistochrone.errors import InvalidInputError


def make_law(law: Law | str, arm, config: LawConfig, task: TaskConfig | None = None, grid=None):
    """The stiffness law ``law`` set up for ``arm``.

    MPC-VST (:class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`) plans each joint
    from ``task.q0`` to ``task.q_target`` under ``K_sigma``, tightened near the
    C-obstacles perceived on ``grid`` (a :class:`cforce.CGrid`), with ``config.mpc``'s
    settings and V-VST's softest stiffness (``levels["min"]``); it needs ``task``.

    ``K1 = K_sigma / spp`` (Pa rad/s: ``sigma |qdot| = spp K1 = K_sigma``) and
    ``K2 = sigma_max / spp * cf_F0`` (Pa N m: softening from ``|F_R| = cf_F0`` on),
    ``spp`` the actuators' stiffness per pressure.
    """
    law = Law.parse(law)
    if law is Law.MPC_VST:
        if task is None:
            raise InvalidInputError("MPC-VST needs the task (its start and goals)", name="task")
        lo = arm.levels["min"]  # V-VST's: the plans' softest stiffness and the fallback's
        return MPCArmLaw(arm, task.q0, task.q_target, config.K_sigma, config.mpc, grid, lo)
    spp = np.array([a.stiffness_per_pressure for a in arm.actuators])
    K1 = np.asarray(config.K_sigma) / spp
    K2 = arm.sigma_max / spp * config.cf_F0
    floor = arm.levels["cf_vst_b_floor"]
    low = arm.levels["min"]
    if law is Law.MAX:
        return MaxStiffness(arm)
    if law is Law.MIN:
        return MinStiffness(arm, fraction=low)
    if law is Law.V_VST:
        return VelocityVST(arm, K1=K1, lo=low, hi=1.0)
    if law is Law.CF_VST_A:
        return CForceVST(arm, K2=K2, lo=low, hi=1.0)
    if law is Law.CF_VST_B:
        return CForceVST(arm, K2=K2, lo=floor, hi=1.0)
    return BlendedVST(arm, K1=K1, gamma=K1 / config.gamma_F0, lo=floor, hi=1.0)


def make_force(method: Method | str, grid, config: ForceConfig):
    """The C-force ``method`` on ``grid`` (a :class:`cforce.CGrid`)."""
    method = Method.parse(method)
    if method is Method.STATIC:
        return StaticCForce(grid, K_S=config.K_S, radius=config.radius)
    if method is Method.COG:
        return COGCForce(grid, K_S=config.K_S, K=config.K_velocity, radius=config.radius)
    if method is Method.MD:
        return MDCForce(grid, K_S=config.K_S, K=config.K_velocity, radius=config.radius)
    return PDCForce(grid, K_S=config.K_S, K=config.K_derivative, radius=config.radius)
