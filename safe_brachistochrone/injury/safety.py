"""Injury bounds as smooth speed limits usable inside CasADi: ``|v| <= v_max(sigma)``.

The safe brachistochrone (Tonietti, Schiavi and Bicchi, ICRA 2005; Eq. (1)
of the paper, ``f(sigma, v) <= K_sigma``) bounds the injury of an unforeseen
impact at every instant. Three injury measures are offered:

- :class:`LinearSafety`: the paper's suboptimal rule ``f(sigma, v) = sigma v``
  on the joint, ``sigma |qdot| <= K_sigma`` (``sigma`` N m/rad, ``qdot`` rad/s,
  ``K_sigma`` N m/s). Exact, no fit.
- :class:`HICSafety`: ``HIC(sigma, v) = h(sigma) v^2.5 <= HIC_max``, so
  ``v_max = (HIC_max / h(sigma))^0.4``.
- :class:`ISO15066Safety`: the peak force ``g(sigma) v`` of the impact on an
  ISO/TS 15066 body region within its permissible force (twice the
  quasi-static value for a transient contact), ``v_max = F_max / g(sigma)``.
  In the rigid limit this is the ISO formula ``F_max / sqrt(mu k)``.

``h`` and ``g`` are tabulated by :func:`safe_brachistochrone.injury.table.injury_table`
(exact homogeneity in speed), and ``log v_max`` is a monotone piecewise cubic
(PCHIP, C1) in ``log sigma`` through the table, written as a casadi
expression too, shifted down to be conservative at independent check points
halfway between the table points. :attr:`SpeedLimit.fit_error` is its
largest relative deviation there.

Modelling choice for one joint: the impact point sits at ``lever`` (m) from
the axis and moves at ``v = lever |qdot|``. A point mass there with the same
kinetic energy at the same ``qdot`` is ``J / lever^2``, so the link side is
``J_l / lever^2`` and the rotor side ``J_r / lever^2`` (kg), and the
transmission spring with the same energy for the same arc is
``sigma / lever^2`` (N/m). This is exact for a 1-dof link hitting normally.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.interpolate import PchipInterpolator

from cforce.checks import positive, positive_int
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.iso15066 import BodyRegion, body_region
from safe_brachistochrone.injury.table import injury_table


def _is_symbolic(x) -> bool:
    return isinstance(x, ca.SX | ca.MX | ca.DM)


@dataclass(frozen=True)
class SpeedLimit:
    """A speed bound ``|v| <= v_max(sigma)``: m/s against N/m, or rad/s against N m/rad.

    ``log v_max`` is a monotone piecewise cubic (Fritsch-Carlson PCHIP, C1) in
    ``log sigma`` through a table of exact values (``scipy.interpolate.PchipInterpolator``),
    written out as a casadi expression too. Outside the table's range it is
    held at the end values. The linear rule is ``v_max = K_sigma / sigma`` (``K_sigma``).

    Attributes:
        breaks: ``log sigma`` of the table points (increasing).
        coefficients: ``(4, len(breaks) - 1)`` local cubic coefficients, highest power first.
        table_sigma, table_v_max: the exact table the fit passes through (after the shift).
        check_sigma, check_v_max: exact values halfway (in log) between table points.
        fit_error: largest relative deviation ``|v_fit / v_exact - 1|`` at the check points
            (0 for the linear rule).
        K_sigma: the bound of the linear rule ``sigma |v| <= K_sigma``, else ``None``.
    """

    breaks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    coefficients: np.ndarray = field(default_factory=lambda: np.zeros((4, 0)))
    table_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    table_v_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    check_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    check_v_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fit_error: float = 0.0
    K_sigma: float | None = None

    def log_v_max(self, sigma):
        """``log v_max(sigma)`` of the fit (float, numpy array or casadi expression)."""
        b, c = self.breaks, self.coefficients
        if c.shape[1] == 0:  # one table point: a constant
            return np.log(self.table_v_max[0]) + 0.0 * (
                ca.log(sigma) if _is_symbolic(sigma) else np.log(sigma)
            )
        if _is_symbolic(sigma):
            x = ca.fmin(ca.fmax(ca.log(sigma), b[0]), b[-1])

            def piece(i):
                d = x - b[i]
                return ((c[0, i] * d + c[1, i]) * d + c[2, i]) * d + c[3, i]

            out = piece(c.shape[1] - 1)
            for i in range(c.shape[1] - 2, -1, -1):
                out = ca.if_else(x < b[i + 1], piece(i), out)
            return out
        x = np.clip(np.log(np.asarray(sigma, dtype=float)), b[0], b[-1])
        i = np.clip(np.searchsorted(b, x, side="right") - 1, 0, c.shape[1] - 1)
        d = x - b[i]
        return ((c[0, i] * d + c[1, i]) * d + c[2, i]) * d + c[3, i]

    def v_max(self, sigma):
        """The fitted bound at ``sigma`` (float, numpy array or casadi expression)."""
        if self.K_sigma is not None:
            return self.K_sigma / sigma
        return (ca.exp if _is_symbolic(sigma) else np.exp)(self.log_v_max(sigma))

    def constraints(self, sigma, v) -> list:
        """Expressions that must be ``<= 0``: the bound on both signs of ``v``, smooth."""
        if self.K_sigma is not None:
            return [sigma * v - self.K_sigma, -sigma * v - self.K_sigma]
        limit = self.v_max(sigma)
        return [v - limit, -v - limit]

    def violation(self, sigma, v) -> np.ndarray:
        """``max(0, |v| - v_max(sigma))`` with the fitted bound (what the optimiser enforced)."""
        sigma, v = np.asarray(sigma, dtype=float), np.asarray(v, dtype=float)
        return np.maximum(np.abs(v) - self.v_max(sigma), 0.0)

    def scaled(self, sigma_factor: float, v_factor: float) -> SpeedLimit:
        """The same bound with ``sigma -> sigma_factor sigma`` and ``v -> v_factor v``."""
        c = self.coefficients.copy()
        if c.shape[1]:
            c[3] += math.log(v_factor)
        return replace(
            self,
            breaks=self.breaks + math.log(sigma_factor),
            coefficients=c,
            table_sigma=self.table_sigma * sigma_factor,
            table_v_max=self.table_v_max * v_factor,
            check_sigma=self.check_sigma * sigma_factor,
            check_v_max=self.check_v_max * v_factor,
            K_sigma=None if self.K_sigma is None else self.K_sigma * sigma_factor * v_factor,
        )


def fit_speed_limit(
    sigma: np.ndarray, v_max: np.ndarray, check_sigma: np.ndarray, check_v_max: np.ndarray
) -> SpeedLimit:
    """Monotone PCHIP of ``log v_max`` in ``log sigma`` through a table, made conservative.

    The table is first replaced by its running minimum from the soft end (so
    the interpolant is non-increasing: injury grows with stiffness; where the
    exact curve has small bumps this errs on the safe side). The interpolant
    is then shifted down by its largest excess over the exact values at the
    independent check points (halfway between table points), so it is
    conservative on the table and on the check points; ``fit_error`` is the
    largest relative deviation at the check points after the shift.
    """
    sigma, v_max = np.asarray(sigma, float), np.asarray(v_max, float)
    check_sigma, check_v_max = np.asarray(check_sigma, float), np.asarray(check_v_max, float)
    v_mono = np.minimum.accumulate(v_max)
    if sigma.size == 1:
        return SpeedLimit(np.log(sigma), np.zeros((4, 0)), sigma, v_mono)
    interp = PchipInterpolator(np.log(sigma), np.log(v_mono))
    limit = SpeedLimit(np.log(sigma), np.array(interp.c), sigma, v_mono, check_sigma, check_v_max)
    excess = max(float(np.max(limit.log_v_max(check_sigma) - np.log(check_v_max))), 0.0)
    if excess:
        c = limit.coefficients.copy()
        c[3] -= excess
        limit = replace(limit, coefficients=c, table_v_max=v_mono * math.exp(-excess))
    error = float(np.max(np.abs(limit.v_max(check_sigma) / check_v_max - 1.0)))
    return replace(limit, fit_error=error)


class Safety:
    """An injury bound; :meth:`for_joint` and :meth:`for_point` give the speed limits."""

    name = "safety"

    def for_point(
        self, rotor_mass: float, link_mass: float, k_lo: float, k_hi: float
    ) -> SpeedLimit:
        """Limit on an impact point's speed (m/s) against translational stiffness (N/m)."""
        raise NotImplementedError

    def for_joint(self, joint: VSAJoint) -> SpeedLimit:
        """Limit on the joint speed ``|qdot|`` (rad/s) against the joint stiffness (N m/rad).

        The impact point at ``self.lever`` m: masses ``J / lever^2``, spring ``sigma / lever^2``.
        """
        lever = self.lever
        point = self.for_point(
            joint.rotor_inertia / lever**2,
            joint.link_inertia / lever**2,
            joint.sigma_min / lever**2,
            joint.sigma_max / lever**2,
        )
        return point.scaled(lever**2, 1.0 / lever)

    def describe(self) -> dict:
        """A JSON-ready description."""
        return {"kind": self.name}


@dataclass(frozen=True)
class LinearSafety(Safety):
    """The paper's rule ``sigma |qdot| <= K_sigma`` (Eq. 1, Sec. IV), ``K_sigma`` in N m/s."""

    K_sigma: float
    name = "linear"

    def __post_init__(self) -> None:
        positive("K_sigma", self.K_sigma)

    def for_joint(self, joint: VSAJoint) -> SpeedLimit:
        return SpeedLimit(K_sigma=float(self.K_sigma))

    def for_point(self, rotor_mass, link_mass, k_lo, k_hi) -> SpeedLimit:
        return SpeedLimit(K_sigma=float(self.K_sigma))

    def describe(self) -> dict:
        return {"kind": self.name, "K": self.K_sigma}


MAX_TABLE = 10_000
"""Limit of ``n_table``: each entry is one impact simulation (a few ms)."""


@dataclass(frozen=True, kw_only=True)
class _TabulatedSafety(Safety):
    lever: float = 0.5
    n_table: int = 25

    def _check(self) -> None:
        positive("lever", self.lever, "m")
        if positive_int("n_table", self.n_table, limit=MAX_TABLE) < 2:
            raise InvalidInputError(
                f"n_table must be an integer >= 2, got {self.n_table!r}",
                name="n_table",
                value=self.n_table,
            )

    def _body(self) -> tuple[float, float]:
        raise NotImplementedError

    def _v_max(self, table) -> np.ndarray:
        raise NotImplementedError

    def for_point(self, rotor_mass, link_mass, k_lo, k_hi) -> SpeedLimit:
        """Tabulate ``n_table`` stiffnesses log-spaced on ``[k_lo, k_hi]`` N/m and the midpoints."""
        body_mass, k_cov = self._body()
        if not 0 < k_lo <= k_hi:
            raise InvalidInputError(f"need 0 < k_lo <= k_hi, got {k_lo}, {k_hi} N/m")
        n = 1 if k_hi == k_lo else self.n_table
        grid = np.geomspace(k_lo, k_hi, 2 * n - 1)
        table = injury_table(grid, rotor_mass, link_mass, body_mass, k_cov)
        v = self._v_max(table)
        return fit_speed_limit(grid[::2], v[::2], grid[1::2], v[1::2])


@dataclass(frozen=True)
class HICSafety(_TabulatedSafety):
    """``HIC(sigma, v) <= HIC_max``: a free head of ``body_mass`` kg, a cover of ``K_cov`` N/m.

    ``lever`` (m) maps joint speed to impact speed (module docstring); the
    defaults are the HIC literature's head example (4 kg, 25 kN/m).
    """

    HIC_max: float
    body_mass: float = 4.0
    K_cov: float = 25e3
    name = "hic"

    def __post_init__(self) -> None:
        for n in ("HIC_max", "body_mass", "K_cov"):
            positive(n, getattr(self, n))
        self._check()

    def _body(self):
        return self.body_mass, self.K_cov

    def _v_max(self, table):
        return (self.HIC_max / table.h) ** 0.4

    def describe(self) -> dict:
        return {
            "kind": self.name,
            "HIC_max": self.HIC_max,
            "body_mass": self.body_mass,
            "K_cov": self.K_cov,
            "lever": self.lever,
        }


@dataclass(frozen=True)
class ISO15066Safety(_TabulatedSafety):
    """Peak impact force on an ISO/TS 15066 body region within its permissible force.

    ``region`` is a name of :data:`safe_brachistochrone.injury.iso15066.BODY_REGIONS`
    (its stiffness is the cover spring, its mass the free body); ``transient``
    allows twice the quasi-static force.
    """

    region: str
    transient: bool = True
    name = "iso15066"

    def __post_init__(self) -> None:
        body_region(self.region)
        if not isinstance(self.transient, bool):
            raise InvalidInputError(
                f"transient must be True or False, got {self.transient!r}",
                name="transient",
                value=self.transient,
            )
        self._check()

    @property
    def body(self) -> BodyRegion:
        return body_region(self.region)

    def _body(self):
        return self.body.mass, self.body.stiffness

    def _v_max(self, table):
        return self.body.max_force(self.transient) / table.g

    def describe(self) -> dict:
        return {
            "kind": self.name,
            "region": self.region,
            "transient": self.transient,
            "lever": self.lever,
        }
