"""Injury models: the impact of an elastic robot on a free body part, HIC, peak force, ISO/TS 15066.

The impact chain (REFERENCE.md, "Injury models") is translational::

    rotor (m_r) --sigma-- link (m_l) --K_cov (cover, unilateral)-- body part (m_b, free)

At contact the rotor and the link move at the impact speed ``v`` with the
transmission spring at rest; the body part is at rest. The cover spring only
pushes: contact is lost when it would pull, and may be regained later (the
rotor can drive the link into the body again). Until then the chain is a
linear system, and the unilateral force ``K_cov max(0, x_l - x_b)`` is
positively homogeneous, so scaling ``v`` scales every position, speed and
force by the same factor at unchanged times: **HIC = h(sigma) v^(5/2)** and
**peak force = g(sigma) v** exactly. :func:`injury_table` therefore tabulates
``h`` and ``g`` at ``v = 1 m/s`` once.

The simulation is exact up to rounding: within a contact mode the state
evolves by the matrix exponential of the mode's linear dynamics, sampled on a
uniform grid; mode switches are located by root finding on the exact flow.

HIC (Head Injury Criterion) is the largest, over windows ``t2 - t1 <= 15 ms``,
of ``(t2 - t1) (mean acceleration over the window, in g)^2.5``; :func:`hic`
maximises it exactly over all pairs of samples (:func:`hic_brute_force` is
the obvious double loop it is tested against).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from safe_brachistochrone.errors import InvalidInputError

STANDARD_GRAVITY = 9.80665
"""m/s^2, the g that HIC accelerations are measured in."""

HIC_WINDOW = 0.015
"""s, the longest HIC window (HIC15)."""


def _best_window_factor() -> tuple[float, float]:
    # HIC of a half-sine pulse a = A sin(w t), window symmetric about the peak,
    # half-width x / w: (2x/w)^-1.5 (2 A sin(x)/w)^2.5 = (2 A^2.5 / w) sin(x)^2.5 / x^1.5.
    # Stationary where tan x = (5/3) x; the whole pulse is x = pi/2.
    x = brentq(lambda x: math.tan(x) - 5.0 / 3.0 * x, 0.5, 1.5, xtol=1e-15)
    return x, (math.sin(x) ** 2.5 / x**1.5) / ((2.0 / math.pi) ** 1.5)


HALF_SINE_BEST_HALF_WIDTH, HALF_SINE_BEST_WINDOW_FACTOR = _best_window_factor()
"""Half-sine pulse ``A sin(w t)``: the HIC-optimal window is ``[pi/2 - x*, pi/2 + x*] / w``
with ``tan x* = (5/3) x*`` (``x* = 1.05279``), and its HIC is 1.28226 times the
HIC of the whole pulse (derived here; REFERENCE.md quotes 1.2823)."""


@dataclass(frozen=True)
class ImpactResult:
    """The simulated impact of :func:`impact`.

    Attributes:
        hic: HIC15 of the body part's acceleration (dimensionless, accelerations in g).
        hic_window: ``(t1, t2)`` of the maximising window, s.
        peak_force: largest contact force, N.
        impulse: time integral of the contact force, N s (the momentum given to the body).
        t: sample times, s.
        force: contact force at ``t``, N.
        head_acceleration: body-part acceleration at ``t``, m/s^2.
        contacts: number of separate contact phases.
    """

    hic: float
    hic_window: tuple[float, float]
    peak_force: float
    impulse: float
    t: np.ndarray
    force: np.ndarray
    head_acceleration: np.ndarray
    contacts: int


def _positive(name: str, value: float, allow_inf: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a positive number, got {value!r}") from None
    if not (value > 0) or (math.isinf(value) and not allow_inf) or math.isnan(value):
        extra = " or inf" if allow_inf else ""
        raise InvalidInputError(f"{name} must be a positive finite number{extra}, got {value!r}")
    return value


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
        samples_per_period: samples per period of the fastest contact mode.
        t_max: simulated time limit, s (the simulation ends earlier once the
            body part moves away faster than the link can ever move).
    """
    sigma = _positive("sigma", sigma, allow_inf=True)
    v = _positive("v", v)
    m_r, m_l = _positive("rotor_mass", rotor_mass), _positive("link_mass", link_mass)
    m_b, k_cov = _positive("body_mass", body_mass), _positive("K_cov", K_cov)
    if int(samples_per_period) < 8:
        raise InvalidInputError(f"samples_per_period must be >= 8, got {samples_per_period!r}")
    a_contact, a_free, pen, x0, masses = _chain_matrices(sigma, m_r, m_l, m_b, k_cov)
    x0 = v * x0
    n = len(masses)
    omega = np.abs(np.linalg.eigvals(a_contact).imag).max()
    h_contact = 2.0 * math.pi / omega / int(samples_per_period)
    # In free flight the force is zero; samples there only serve to find a new
    # contact, and the fastest free motion is the rotor-link oscillation.
    omega_free = np.abs(np.linalg.eigvals(a_free).imag).max()
    block = 256
    h_free = min(2.0 * math.pi / omega_free / 64.0 if omega_free > 0 else t_max, t_max / block)
    steps = {}
    for name, a, h in (("contact", a_contact, h_contact), ("free", a_free, h_free)):
        phi = expm(a * h)
        stack = np.empty((block, 2 * n, 2 * n))
        stack[0] = np.eye(2 * n)
        for k in range(1, block):
            stack[k] = phi @ stack[k - 1]
        steps[name] = (a, stack, h)

    def robot_cannot_catch_up(x: np.ndarray) -> bool:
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

    times, states = [np.zeros(1)], [x0[None, :]]
    t0, x, mode, contacts = 0.0, x0, "contact", 1
    while t0 < t_max:
        a, stack, h = steps[mode]
        xs = stack[1:] @ x  # the next block - 1 samples
        p = xs @ pen
        crossed = np.flatnonzero(p < 0) if mode == "contact" else np.flatnonzero(p > 0)
        if crossed.size == 0:
            times.append(t0 + h * np.arange(1, block))
            states.append(xs)
            t0, x = t0 + h * (block - 1), xs[-1]
            if mode == "free" and robot_cannot_catch_up(x):
                break
            continue
        k = int(crossed[0])  # switch between sample k (k = 0: x) and k + 1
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
        mode = "free" if mode == "contact" else "contact"
        contacts += mode == "contact"
        if mode == "free" and robot_cannot_catch_up(x):
            break
    t = np.concatenate(times)
    xs = np.concatenate(states)
    force = k_cov * np.maximum(xs @ pen, 0.0)
    acc = force / m_b
    value, window = hic(t, acc / STANDARD_GRAVITY)
    impulse = float(np.trapezoid(force, t))
    return ImpactResult(
        hic=value,
        hic_window=window,
        peak_force=float(force.max()),
        impulse=impulse,
        t=t,
        force=force,
        head_acceleration=acc,
        contacts=contacts,
    )


def hic(
    t: np.ndarray, acceleration_g: np.ndarray, window: float = HIC_WINDOW, refine: bool = True
) -> tuple[float, tuple[float, float]]:
    """HIC of a sampled acceleration, exactly maximised over all pairs of samples.

    ``HIC = max_{t_j - t_i <= window} (t_j - t_i) (int_{t_i}^{t_j} |a| dt / (t_j - t_i))^2.5``
    with the integral by the trapezoidal rule on the samples (any, also
    non-uniform, increasing ``t`` in s; ``acceleration_g`` in g; its magnitude
    is used, as HIC uses the resultant acceleration). Vectorised over window
    starts, one pass per index lag: O(n w) for ``w`` samples per window.

    With ``refine`` (default), windows of exactly ``window`` with one end on a
    sample and the other between samples are searched too: when the window
    limit binds, this removes the O(h) error of sample-aligned ends (the
    remaining error, from the shift along the limit, is O(h^2)).

    Returns:
        ``(HIC, (t1, t2))``.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(acceleration_g, dtype=float))
    if t.ndim != 1 or t.shape != a.shape or t.size < 2:
        raise InvalidInputError(
            f"t and acceleration must be 1-D of equal length >= 2, got {t.shape}, {a.shape}"
        )
    if np.any(np.diff(t) <= 0):
        raise InvalidInputError("t must be strictly increasing")
    integral = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))))
    best, best_window = 0.0, (float(t[0]), float(t[0]))
    limit = window * (1.0 + 1e-12)
    for lag in range(1, t.size):
        dt = t[lag:] - t[:-lag]
        valid = dt <= limit
        if not valid.any():
            break  # dt grows with the lag for every start
        values = np.where(
            valid,
            np.maximum(integral[lag:] - integral[:-lag], 0.0) ** 2.5
            / np.where(valid, dt, 1.0) ** 1.5,
            -1.0,
        )
        i = int(np.argmax(values))
        if values[i] > best:
            best, best_window = float(values[i]), (float(t[i]), float(t[i + lag]))
    if refine and t[-1] - t[0] > window:
        # Windows of exactly ``window`` starting or ending on a sample, with the other end
        # between samples (a linear between samples, as in the trapezoidal rule): when
        # the 15 ms limit binds, the best window's ends are generally not samples.
        def integral_at(x: np.ndarray) -> np.ndarray:
            j = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
            s = x - t[j]
            a_x = a[j] + (a[j + 1] - a[j]) * s / (t[j + 1] - t[j])
            return integral[j] + 0.5 * (a[j] + a_x) * s

        starts = t[t + window <= t[-1]]
        ends = t[t - window >= t[0]]
        for t1 in (starts, ends - window):
            values = (
                np.maximum(integral_at(t1 + window) - integral_at(t1), 0.0) ** 2.5 / window**1.5
            )
            i = int(np.argmax(values))
            if values[i] > best:
                best, best_window = float(values[i]), (float(t1[i]), float(t1[i] + window))
    return best, best_window


def hic_brute_force(t: np.ndarray, acceleration_g: np.ndarray, window: float = HIC_WINDOW) -> float:
    """The obvious double loop over sample pairs that :func:`hic` is tested against."""
    t = list(map(float, t))
    a = [abs(float(x)) for x in acceleration_g]
    best = 0.0
    for i in range(len(t)):
        area = 0.0
        for j in range(i + 1, len(t)):
            area += 0.5 * (a[j] + a[j - 1]) * (t[j] - t[j - 1])
            if t[j] - t[i] > window * (1.0 + 1e-12):
                break
            best = max(best, (t[j] - t[i]) * (area / (t[j] - t[i])) ** 2.5)
    return best


def hic_rigid(
    robot_mass: float, body_mass: float, K_cov: float, v: float, window: float | None = HIC_WINDOW
) -> float:
    """Closed-form HIC of a rigid robot mass hitting a free body part through a cover spring.

    The force is a half sine of angular frequency ``omega = sqrt(K_cov / mu)``,
    ``mu = M_r M_h / (M_r + M_h)``, and peak head acceleration
    ``A = v sqrt(K_cov / M_h) sqrt(M_r / (M_r + M_h))`` (REFERENCE.md). A window
    symmetric about the peak of half-width ``x / omega`` gives
    ``HIC = 2 A^2.5 / omega sin(x)^2.5 / x^1.5 / g^2.5``, largest at
    ``tan x = 5 x / 3`` (1.28226 times the whole-pulse value
    ``2 (2/pi)^1.5 (K_cov/M_h)^(3/4) (M_r/(M_r+M_h))^(7/4) v^2.5 / g^2.5``);
    if that window is longer than ``window`` (s), the longest allowed window wins
    (``window=None``: no limit). Masses in kg, ``K_cov`` in N/m, ``v`` in m/s.

    REFERENCE.md's example (head 4 kg, ``M_r`` 4 kg, ``K_cov`` 25 kN/m, 1 m/s,
    "HIC about 0.90") is the unlimited value 0.904: its best window is
    18.8 ms, so HIC15 is 0.8620.
    """
    m_r, m_h = _positive("robot_mass", robot_mass), _positive("body_mass", body_mass)
    k, v = _positive("K_cov", K_cov), _positive("v", v)
    mu = m_r * m_h / (m_r + m_h)
    omega = math.sqrt(k / mu)
    amplitude = v * math.sqrt(k / m_h) * math.sqrt(m_r / (m_r + m_h)) / STANDARD_GRAVITY
    x = (
        HALF_SINE_BEST_HALF_WIDTH
        if window is None
        else min(HALF_SINE_BEST_HALF_WIDTH, 0.5 * window * omega)
    )
    return 2.0 * amplitude**2.5 / omega * math.sin(x) ** 2.5 / x**1.5


def peak_force_rigid(robot_mass: float, body_mass: float, K_cov: float, v: float) -> float:
    """Peak contact force of the rigid impact, ``v sqrt(mu K_cov)``, N."""
    m_r, m_h = _positive("robot_mass", robot_mass), _positive("body_mass", body_mass)
    mu = m_r * m_h / (m_r + m_h)
    return _positive("v", v) * math.sqrt(mu * _positive("K_cov", K_cov))


@dataclass(frozen=True)
class InjuryTable:
    """``h(sigma)`` and ``g(sigma)``: HIC and peak force at 1 m/s, by homogeneity
    ``HIC(sigma, v) = h(sigma) v^2.5`` and ``F(sigma, v) = g(sigma) v``.

    Attributes:
        sigma: translational transmission stiffness, N/m (increasing).
        h: HIC at 1 m/s (per (m/s)^2.5).
        g: peak force at 1 m/s, N s/m.
        rotor_mass, link_mass, body_mass: kg; K_cov: N/m.
    """

    sigma: np.ndarray
    h: np.ndarray
    g: np.ndarray
    rotor_mass: float
    link_mass: float
    body_mass: float
    K_cov: float

    def hic(self, sigma: float, v: float) -> float:
        """HIC at stiffness ``sigma`` (N/m) and speed ``v`` (m/s), interpolated in log-log."""
        return (
            float(np.exp(np.interp(math.log(sigma), np.log(self.sigma), np.log(self.h)))) * v**2.5
        )


def injury_table(
    sigmas: np.ndarray,
    rotor_mass: float,
    link_mass: float,
    body_mass: float,
    K_cov: float,
    samples_per_period: int = 400,
) -> InjuryTable:
    """Tabulate ``h(sigma)`` and ``g(sigma)`` by simulating :func:`impact` at ``v = 1`` m/s."""
    sigmas = np.asarray(sigmas, dtype=float)
    if sigmas.ndim != 1 or sigmas.size == 0 or np.any(np.diff(sigmas) <= 0):
        raise InvalidInputError("sigmas must be a non-empty increasing 1-D array (N/m)")
    results = [
        impact(s, 1.0, rotor_mass, link_mass, body_mass, K_cov, samples_per_period) for s in sigmas
    ]
    return InjuryTable(
        sigma=sigmas,
        h=np.array([r.hic for r in results]),
        g=np.array([r.peak_force for r in results]),
        rotor_mass=float(rotor_mass),
        link_mass=float(link_mass),
        body_mass=float(body_mass),
        K_cov=float(K_cov),
    )


@dataclass(frozen=True)
class BodyRegion:
    """An ISO/TS 15066 body region (effective stiffness N/m, effective mass kg, force N)."""

    name: str
    stiffness: float
    mass: float
    force_quasi_static: float

    def max_force(self, transient: bool = True) -> float:
        """Permissible force, N: transient contact may reach twice the quasi-static value."""
        return (2.0 if transient else 1.0) * self.force_quasi_static


# ISO/TS 15066:2016 Annex A, as quoted in public code and notes (REFERENCE.md;
# not checked against the standard itself): k (N/mm -> N/m), m_h (kg), F (N).
BODY_REGIONS: dict[str, BodyRegion] = {
    r.name: r
    for r in (
        BodyRegion("skull", 150e3, 4.4, 130.0),
        BodyRegion("face", 75e3, 4.4, 65.0),
        BodyRegion("neck", 50e3, 1.2, 150.0),
        BodyRegion("back", 35e3, 40.0, 210.0),
        BodyRegion("chest", 25e3, 40.0, 140.0),
        BodyRegion("abdomen", 10e3, 40.0, 110.0),
        BodyRegion("pelvis", 25e3, 40.0, 180.0),
        BodyRegion("upper_arm", 30e3, 3.0, 150.0),
        BodyRegion("lower_arm", 40e3, 2.0, 160.0),
        BodyRegion("hand", 75e3, 0.6, 140.0),
        BodyRegion("thigh", 50e3, 75.0, 220.0),
        BodyRegion("lower_leg", 60e3, 75.0, 130.0),
    )
}


def body_region(name: str) -> BodyRegion:
    """The ISO/TS 15066 region called ``name`` (see :data:`BODY_REGIONS`)."""
    try:
        return BODY_REGIONS[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown body region {name!r}; known: {', '.join(BODY_REGIONS)}"
        ) from None


def iso15066_effective_mass(moving_mass: float, payload: float = 0.0) -> float:
    """ISO/TS 15066 effective robot mass ``M/2 + m_payload``, kg (as quoted in public notes)."""
    return 0.5 * _positive("moving_mass", moving_mass) + float(payload)


def iso15066_max_speed(
    region: str | BodyRegion, robot_mass: float, transient: bool = True
) -> float:
    """ISO/TS 15066 largest relative speed ``F_max / sqrt(mu k)``, m/s.

    ``mu = (1/m_h + 1/m_r)^-1`` with ``robot_mass`` the effective robot mass, kg.
    This is the rigid limit of :func:`impact`'s peak force (``g(inf) = sqrt(mu k)``).
    """
    r = region if isinstance(region, BodyRegion) else body_region(region)
    m_r = _positive("robot_mass", robot_mass)
    mu = 1.0 / (1.0 / r.mass + 1.0 / m_r)
    return r.max_force(transient) / math.sqrt(mu * r.stiffness)
