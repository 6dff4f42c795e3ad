"""The impact of an elastic robot on a free body part, simulated exactly.

The impact chain is translational::

    rotor (m_r) --sigma-- link (m_l) --K_cov (cover, unilateral)-- body part (m_b, free)

At contact the rotor and the link move at the impact speed ``v`` with the
transmission spring at rest; the body part is at rest. The cover spring only
pushes: contact is lost when it would pull, and may be regained later (the
rotor can drive the link into the body again). Until then the chain is a
linear system, and the unilateral force ``K_cov max(0, x_l - x_b)`` is
positively homogeneous, so scaling ``v`` scales every position, speed and
force by the same factor at unchanged times: **HIC = h(sigma) v^(5/2)** and
**peak force = g(sigma) v** exactly (:mod:`safe_brachistochrone.injury.table`
tabulates ``h`` and ``g`` at ``v = 1 m/s`` once).

The simulation is exact up to rounding: within a contact mode the state
evolves by the matrix exponential of the mode's linear dynamics, sampled on a
uniform grid; mode switches are located by root finding on the exact flow.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from cforce.checks import positive, positive_int
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.injury.head_injury import STANDARD_GRAVITY, hic

MAX_SAMPLES_PER_PERIOD = 100_000
"""Limit of ``samples_per_period``: 100 times the finest resolution HIC converges at."""

_BLOCK = 256
"""Samples per block of the precomputed powers of a mode's one-step flow."""


@dataclass(frozen=True)
class ImpactResult:
    """The simulated impact of :func:`impact`.

    Attributes:
        hic: HIC15 of the body part's acceleration (dimensionless, accelerations in g).
        hic_window_s: ``(t1, t2)`` of the maximising window, s.
        peak_force: largest contact force, N.
        impulse: time integral of the contact force, N s (the momentum given to the body).
        t: sample times, s.
        force: contact force at ``t``, N.
        head_acceleration: body-part acceleration at ``t``, m/s^2.
        contacts: number of separate contact phases.
    """

    hic: float
    hic_window_s: tuple[float, float]
    peak_force: float
    impulse: float
    t: np.ndarray
    force: np.ndarray
    head_acceleration: np.ndarray
    contacts: int


def _chain_matrices(sigma: float, m_r: float, m_l: float, m_b: float, k_cov: float):
    """State matrices (contact, free) and the penetration row; state = positions then speeds."""
    if math.isinf(sigma):
        masses = np.array([m_r + m_l, m_b])
        springs = []
    else:
        masses = np.array([m_r, m_l, m_b])
        springs = [(0, 1, sigma)]
    n = len(masses)
    link, body = n - 2, n - 1

    def matrix(with_cover: bool) -> np.ndarray:
        stiffness = np.zeros((n, n))
        for i, j, k in springs + ([(link, body, k_cov)] if with_cover else []):
            stiffness[i, i] += k
            stiffness[j, j] += k
            stiffness[i, j] -= k
            stiffness[j, i] -= k
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -stiffness / masses[:, None]
        return a

    penetration = np.zeros(2 * n)
    penetration[link], penetration[body] = 1.0, -1.0
    x0 = np.zeros(2 * n)
    x0[n : body + n] = 1.0  # robot bodies at unit speed, body part at rest
    return matrix(True), matrix(False), penetration, x0, masses


def impact(
    sigma: float,
    v: float,
    rotor_mass: float,
    link_mass: float,
    body_mass: float,
    K_cov: float,
    samples_per_period: int = 400,
    t_max: float = 2.0,
) -> ImpactResult:
    """Simulate the impact of the elastic chain on a free body part (see the module docstring).

    Args:
        sigma: transmission stiffness between rotor and link, N/m; ``math.inf``
            for a rigid link (rotor and link one mass).
        v: impact speed of rotor and link, m/s (> 0).
        rotor_mass, link_mass: effective masses at the impact point, kg.
        body_mass: mass of the free body part, kg.
        K_cov: stiffness of the cover (and of the body surface), N/m.
        samples_per_period: samples per period of the fastest contact mode, an
            integer in ``[8, MAX_SAMPLES_PER_PERIOD]``.
        t_max: simulated time limit, s (the simulation ends earlier once the
            body part moves away faster than the link can ever move).
    """
    sigma = positive("sigma", sigma, allow_inf=True)
    v = positive("v", v)
    m_r, m_l = positive("rotor_mass", rotor_mass), positive("link_mass", link_mass)
    m_b, k_cov = positive("body_mass", body_mass), positive("K_cov", K_cov)
    n = positive_int("samples_per_period", samples_per_period, limit=MAX_SAMPLES_PER_PERIOD)
    if n < 8:
        raise InvalidInputError(
            f"samples_per_period must be >= 8, got {samples_per_period!r}",
            name="samples_per_period",
            value=samples_per_period,
        )
    t_max = positive("t_max", t_max, "s")
    a_contact, a_free, pen, x0, masses = _chain_matrices(sigma, m_r, m_l, m_b, k_cov)
    steps = _mode_steps(a_contact, a_free, n, t_max)
    cannot_catch_up = functools.partial(
        _robot_cannot_catch_up, n=len(masses), sigma=sigma, m_r=m_r, m_l=m_l
    )
    t, xs, contacts = _simulate(steps, pen, v * x0, t_max, cannot_catch_up)
    force = k_cov * np.maximum(xs @ pen, 0.0)
    acc = force / m_b
    value, window = hic(t, acc / STANDARD_GRAVITY)
    impulse = float(np.trapezoid(force, t))
    return ImpactResult(
        hic=value,
        hic_window_s=window,
        peak_force=float(force.max()),
        impulse=impulse,
        t=t,
        force=force,
        head_acceleration=acc,
        contacts=contacts,
    )


def _mode_steps(
    a_contact: np.ndarray, a_free: np.ndarray, samples_per_period: int, t_max: float
) -> dict[bool, tuple[np.ndarray, np.ndarray, float]]:
    """Per mode (``True``: in contact): its matrix, the powers of ``expm(a h)``, ``h`` in s."""
    size = a_contact.shape[0]
    omega = np.abs(np.linalg.eigvals(a_contact).imag).max()
    h_contact = 2.0 * math.pi / omega / int(samples_per_period)
    # In free flight the force is zero; samples there only serve to find a new
    # contact, and the fastest free motion is the rotor-link oscillation.
    omega_free = np.abs(np.linalg.eigvals(a_free).imag).max()
    h_free = min(2.0 * math.pi / omega_free / 64.0 if omega_free > 0 else t_max, t_max / _BLOCK)
    steps = {}
    for in_contact, a, h in ((True, a_contact, h_contact), (False, a_free, h_free)):
        phi = expm(a * h)
        stack = np.empty((_BLOCK, size, size))
        stack[0] = np.eye(size)
        for k in range(1, _BLOCK):
            stack[k] = phi @ stack[k - 1]
        steps[in_contact] = (a, stack, h)
    return steps


def _robot_cannot_catch_up(x: np.ndarray, n: int, sigma: float, m_r: float, m_l: float) -> bool:
    """True when, in free flight, the link can never reach the body part again."""
    v_body, x_body = x[2 * n - 1], x[n - 1]
    if n == 2:
        return v_body >= x[n]
    total = m_r + m_l
    v_cm = (m_r * x[n] + m_l * x[n + 1]) / total
    x_cm = (m_r * x[0] + m_l * x[1]) / total
    # link = cm + m_r/(m_r+m_l) e, e = x_l - x_r oscillating at w_s with amplitude E.
    e, e_dot = x[1] - x[0], x[n + 1] - x[n]
    w_s = math.sqrt(sigma * (1.0 / m_r + 1.0 / m_l))
    reach = m_r / total * math.hypot(e, e_dot / w_s)
    if v_body >= v_cm + reach * w_s:  # the link's speed never exceeds the body's
        return True
    return v_body >= v_cm and x_cm + reach - x_body < 0.0


def _simulate(steps, pen: np.ndarray, x0: np.ndarray, t_max: float, cannot_catch_up):
    """Sample times (s), states and the number of contact phases, from contact at ``x0``."""
    times, states = [np.zeros(1)], [x0[None, :]]
    t0, x, in_contact, contacts = 0.0, x0, True, 1
    while t0 < t_max:
        a, stack, h = steps[in_contact]
        xs = stack[1:] @ x  # the next block - 1 samples
        p = xs @ pen
        crossed = np.flatnonzero(p < 0) if in_contact else np.flatnonzero(p > 0)
        if crossed.size == 0:
            times.append(t0 + h * np.arange(1, _BLOCK))
            states.append(xs)
            t0, x = t0 + h * (_BLOCK - 1), xs[-1]
            if not in_contact and cannot_catch_up(x):
                break
            continue
        t0, x = _switch(a, pen, h, int(crossed[0]), t0, x, xs, times, states)
        in_contact = not in_contact
        contacts += in_contact
        if not in_contact and cannot_catch_up(x):
            break
    return np.concatenate(times), np.concatenate(states), contacts


def _switch(a, pen, h, k, t0, x, xs, times, states) -> tuple[float, np.ndarray]:
    """Log the samples up to a mode switch between sample ``k`` (0: ``x``) and ``k + 1``.

    Appends to ``times`` and ``states``; returns the switch's time (s) and state.
    """
    x_before = x if k == 0 else xs[k - 1]
    if k > 0:
        times.append(t0 + h * np.arange(1, k + 1))
        states.append(xs[:k])
    # An exact root of the penetration on the flow from x_before; pen = 0 at t = 0 is
    # the start of a phase, so search from a tiny offset.
    tau = brentq(
        lambda s, a=a, x0=x_before: pen @ expm(a * s) @ x0,
        1e-12 * h if k == 0 else 0.0,
        h,
        xtol=1e-15 * max(h, 1.0),
        rtol=4 * np.finfo(float).eps,
    )
    x = expm(a * tau) @ x_before
    t0 = t0 + h * k + tau
    if tau < 1e-9 * h:  # the switch falls on the last sample: replace it by the exact switch
        times[-1], states[-1] = times[-1][:-1], states[-1][:-1]
    times.append(np.array([t0]))
    states.append(x[None, :])
    return t0, x


def peak_force_rigid(robot_mass: float, body_mass: float, K_cov: float, v: float) -> float:
    """Peak contact force of the rigid impact, ``v sqrt(mu K_cov)``, N."""
    m_r, m_h = positive("robot_mass", robot_mass), positive("body_mass", body_mass)
    mu = m_r * m_h / (m_r + m_h)
    return positive("v", v) * math.sqrt(mu * positive("K_cov", K_cov))
