"""One McKibben pair's equations in plain floats: the arm simulator's fast path.

:class:`~safe_brachistochrone.sim.elastic_joints.McKibbenJoints` evaluates each
joint's pair through :class:`PairScalars` unless asked for the numpy reference.
"""

from __future__ import annotations

from safe_brachistochrone.hardware.mckibben import McKibbenPair


class PairScalars:
    """One McKibben pair's equations in plain floats: the simulator's fast path.

    For a 3-joint arm, Python float arithmetic beats numpy on 3-element arrays
    by about ten times; the results equal :class:`McKibbenPair`'s to round-off
    (tested in ``tests/safe_brachistochrone/test_simulator.py``). Where the
    command is out of reach, the small linear program that
    :meth:`McKibbenPair.torque_range` solves by vertex enumeration is solved in
    closed form: with all of ``g = 1 - eps`` and ``f(eps)`` positive, the
    stiffest pressures put ``P_t`` max into the muscle of larger ``g``, and the
    largest torque empties muscle 2 unless muscle 1 alone cannot reach ``P_t``
    min at that stiffness (then the corner ``P1 + P2 = P_t min`` on the
    stiffness line).
    """

    __slots__ = (
        "c",
        "k0",
        "rL",
        "eps0",
        "emax",
        "a",
        "b",
        "pm",
        "pt_lo",
        "pt_hi",
        "slack",
    )

    def __init__(self, pair: McKibbenPair) -> None:
        self.c, self.k0, self.rL = pair._c, pair._k0, pair._rL
        self.eps0, self.emax = pair.rest_contraction, pair.max_contraction
        self.a, self.b = pair.a, pair.b
        self.pm, self.pt_lo, self.pt_hi = (
            pair.muscle_pressure_max,
            pair.total_pressure_min,
            pair.total_pressure_max,
        )
        self.slack = 1e-9 * self.pm

    def _eps(self, q: float) -> tuple[float, float]:
        d = self.rL * q
        e1, e2, emax = self.eps0 + d, self.eps0 - d, self.emax
        e1 = 0.0 if e1 < 0.0 else (emax if e1 > emax else e1)
        e2 = 0.0 if e2 < 0.0 else (emax if e2 > emax else e2)
        return e1, e2

    def torque(self, p1: float, p2: float, q: float) -> float:
        e1, e2 = self._eps(q)
        a, b = self.a, self.b
        g1, g2 = 1.0 - e1, 1.0 - e2
        return self.c * (p1 * (a * g1 * g1 - b) - p2 * (a * g2 * g2 - b))

    def stiffness(self, p1: float, p2: float, q: float) -> float:
        d = self.rL * q
        e1, e2 = self.eps0 + d, self.eps0 - d
        s = 0.0
        if 0.0 <= e1 <= self.emax:
            s += p1 * (1.0 - e1)
        if 0.0 <= e2 <= self.emax:
            s += p2 * (1.0 - e2)
        return self.k0 * s

    def pressures(self, tau: float, sigma: float, q: float) -> tuple[float, float, bool]:
        """``(P1, P2, torque_saturated)``: the algorithm of :meth:`McKibbenPair.pressures_for`."""
        e1, e2 = self._eps(q)
        g1, g2 = 1.0 - e1, 1.0 - e2
        f1, f2 = self.a * g1 * g1 - self.b, self.a * g2 * g2 - self.b
        c, k0 = self.c, self.k0
        det = c * k0 * (f1 * g2 + f2 * g1)
        p1 = (k0 * g2 * tau + c * f2 * sigma) / det
        p2 = (c * f1 * sigma - k0 * g1 * tau) / det
        pm, lo_t, hi_t, sl = self.pm, self.pt_lo, self.pt_hi, self.slack
        top = pm + sl
        if -sl <= p1 <= top and -sl <= p2 <= top and lo_t - sl <= p1 + p2 <= hi_t + sl:
            return p1, p2, False
        # The LP of McKibbenPair.torque_range solved by hand (g1, g2, f1, f2 > 0; P_t max <= P max).
        # Stiffness extremes: P_t at a bound, poured into the muscle of larger (smaller) g.
        big, small = (g1, g2) if g1 >= g2 else (g2, g1)
        s_hi = big * min(pm, hi_t) + small * max(0.0, hi_t - pm)
        s_lo = small * min(pm, lo_t) + big * max(0.0, lo_t - pm)
        s = sigma / k0
        s = s_lo if s < s_lo else (s_hi if s > s_hi else s)
        # Largest torque at stiffness <= s: muscle 2 empty and P1 as large as allowed, unless
        # muscle 1 alone cannot reach P_t min; then P_t = P_t min on the stiffness line.
        p_max = min(pm, hi_t, s / g1)
        if p_max >= lo_t * (1 - 1e-12):
            t_hi = c * f1 * p_max
        else:
            x = (s - g2 * lo_t) / (g1 - g2)
            t_hi = c * (f1 * x - f2 * (lo_t - x))
        p_max = min(pm, hi_t, s / g2)  # the mirror image for the most negative torque
        if p_max >= lo_t * (1 - 1e-12):
            t_lo = -c * f2 * p_max
        else:
            y = (s - g1 * lo_t) / (g2 - g1)
            t_lo = c * (f1 * (lo_t - y) - f2 * y)
        tau_slack = 1e-9 * (abs(t_lo) + abs(t_hi))
        saturated = tau < t_lo - tau_slack or tau > t_hi + tau_slack
        u = (t_lo if tau < t_lo else (t_hi if tau > t_hi else tau)) / c
        ratio = 1 + f1 / f2
        lo = max(0.0, u / f1, (lo_t + u / f2) / ratio)
        hi = max(lo, min(pm, (pm * f2 + u) / f1, (hi_t + u / f2) / ratio))
        p1 = (s + g2 * u / f2) / (g1 + g2 * f1 / f2)
        p1 = lo if p1 < lo else (hi if p1 > hi else p1)
        p1 = 0.0 if p1 < 0.0 else (pm if p1 > pm else p1)
        p2 = (p1 * f1 - u) / f2
        p2 = 0.0 if p2 < 0.0 else (pm if p2 > pm else p2)
        return p1, p2, saturated
