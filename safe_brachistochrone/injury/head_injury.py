"""HIC, the Head Injury Criterion, of a sampled acceleration and of the rigid impact.

HIC is the largest, over windows ``t2 - t1 <= 15 ms``, of
``(t2 - t1) (mean acceleration over the window, in g)^2.5``; :func:`hic`
maximises it exactly over all pairs of samples (:func:`hic_brute_force` is the
obvious double loop it is tested against), and :func:`hic_rigid` is the
closed form of a rigid robot mass hitting a free body part through a cover
spring (a half-sine pulse).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from cforce.checks import positive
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
HIC of the whole pulse (derived here; the HIC literature quotes 1.2823)."""


def _checked_signal(t, acceleration_g) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and acceleration magnitudes (g) as float arrays, finite and increasing."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(acceleration_g, dtype=float))
    if t.ndim != 1 or t.shape != a.shape or t.size < 2:
        raise InvalidInputError(
            f"t and acceleration must be 1-D of equal length >= 2, got {t.shape}, {a.shape}"
        )
    for name, x in (("t", t), ("acceleration_g", a)):
        bad = ~np.isfinite(x)
        if bad.any():
            k = int(np.argmax(bad))
            raise InvalidInputError(
                f"{name}[{k}] is {x[k]}: HIC needs finite samples ({int(bad.sum())} are not)",
                name=name,
                value=float(x[k]),
            )
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InvalidInputError(
            f"t must be strictly increasing, t[{k}] = {t[k]} >= t[{k + 1}] = {t[k + 1]}",
            name="t",
        )
    return t, a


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

    Raises:
        InvalidInputError: a NaN or infinite time or acceleration (the first
            named: a gap in a signal is not "no injury"), times not increasing,
            or ``window`` not positive and finite.
    """
    t, a = _checked_signal(t, acceleration_g)
    window = positive("window", window, "s")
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
    t_arr, a_arr = _checked_signal(t, acceleration_g)
    window = positive("window", window, "s")
    t, a = t_arr.tolist(), a_arr.tolist()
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
    ``A = v sqrt(K_cov / M_h) sqrt(M_r / (M_r + M_h))`` (the rigid-impact literature). A window
    symmetric about the peak of half-width ``x / omega`` gives
    ``HIC = 2 A^2.5 / omega sin(x)^2.5 / x^1.5 / g^2.5``, largest at
    ``tan x = 5 x / 3`` (1.28226 times the whole-pulse value
    ``2 (2/pi)^1.5 (K_cov/M_h)^(3/4) (M_r/(M_r+M_h))^(7/4) v^2.5 / g^2.5``);
    if that window is longer than ``window`` (s, positive), the longest allowed window
    wins (``window=None``: no limit). Masses in kg, ``K_cov`` in N/m, ``v`` in m/s
    (all positive and finite).

    The head example of the HIC literature (head 4 kg, ``M_r`` 4 kg,
    ``K_cov`` 25 kN/m, 1 m/s, "HIC about 0.90") is the unlimited value 0.904:
    its best window is 18.8 ms, so HIC15 is 0.8620.
    """
    m_r, m_h = positive("robot_mass", robot_mass), positive("body_mass", body_mass)
    k, v = positive("K_cov", K_cov), positive("v", v)
    window = None if window is None else positive("window", window, "s")
    mu = m_r * m_h / (m_r + m_h)
    omega = math.sqrt(k / mu)
    amplitude = v * math.sqrt(k / m_h) * math.sqrt(m_r / (m_r + m_h)) / STANDARD_GRAVITY
    x = (
        HALF_SINE_BEST_HALF_WIDTH
        if window is None
        else min(HALF_SINE_BEST_HALF_WIDTH, 0.5 * window * omega)
    )
    return 2.0 * amplitude**2.5 / omega * math.sin(x) ** 2.5 / x**1.5
