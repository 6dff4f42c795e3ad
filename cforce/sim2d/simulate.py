"""The 2-D C-space simulator of the paper's Section V.

A point (the configuration ``q`` of a 2-dof arm, rad) runs a point-to-point
task while an elliptic C-obstacle, static or moving
(:class:`~cforce.sim2d.ellipse.EllipseObstacle`), shares the C-space. The
avoidance algorithm (one of the C-forces of :mod:`cforce.forces`) is told the
obstacle only every ``Delta t`` seconds, as a frame rasterised onto a
:class:`~cforce.grid.CGrid`; the last frame holds in between (paper, Section
V: "the obstacle avoidance algorithm knows the real position of the
C-Obstacle only every Delta t seconds").

Dynamics. The point has unit inertia, so torque is acceleration (rad/s^2).
The free-motion controller is a saturated attractor: it tracks the reference
velocity ``v_ref = sat(kp (target - q), max_speed)`` with
``tau_C = kd (v_ref - qdot)``. The applied acceleration is
``tau = tau_C + F_R(q, qdot, t)`` (paper, Section III), limited in norm to
``max_acceleration``; the velocity is then limited in norm to ``max_speed``
(the point's mobility) and the state advanced by semi-implicit Euler at the
control period ``dt``.

Stopping. The run stops when ``|q - target| <= tolerance`` (reached), when
the true, continuous ellipse contains ``q`` at a control instant (collided),
or at ``time_limit``.

Everything the paper calls user-customised (start, target, mobility, the
ellipse's axes, pose and motion, ``Delta t``, gains) is a field of
:class:`Scenario`, loaded from TOML by :func:`load_scenario`; see
``models/scenes/sim2d/*.toml`` for the format.

Metrics (:class:`SimResult`):

* ``min_clearance``: least signed distance (rad) from ``q`` to the true
  ellipse over the run (negative after a collision).
* ``path_length``: length (rad) of the travelled path.
* ``smoothness``: integrated squared jerk ``int |d^3 q/dt^3|^2 dt``
  (rad^2/s^5), the jerk being the finite difference, over one control
  period, of the acceleration actually applied (after both limits). It
  depends on ``dt`` (a jump of the acceleration by ``a`` adds ``a^2/dt``), so
  compare runs at one ``dt``.
* ``direction_changes``: direction reversals, counted per velocity
  component with hysteresis: a component reverses when its sign flips
  between values beyond ``+-reversal_speed`` (default 5 % of ``max_speed``),
  summed over components.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.sim2d.ellipse import EllipseObstacle
from cforce.errors import InvalidInputError, ModelError
from cforce.forces import CForce, COGCForce, MDCForce, PDCForce, StaticCForce
from cforce.grid import CGrid

METHODS: dict[str, type[CForce]] = {
    "static": StaticCForce,
    "cog": COGCForce,
    "md": MDCForce,
    "pd": PDCForce,
}


@dataclass(frozen=True)
class Scenario:
    """A point-to-point task with an elliptic C-obstacle (all fields user-customised).

    Attributes:
        name: label of the scenario.
        start, target: configurations (rad).
        tolerance: reach tolerance (rad).
        time_limit: longest simulated time (s).
        dt: control period (s).
        max_speed: the point's speed limit (rad/s).
        max_acceleration: the point's acceleration limit (rad/s^2).
        kp: attractor gain (1/s): ``v_ref = sat(kp (target - q), max_speed)``.
        kd: velocity-tracking gain (1/s): ``tau_C = kd (v_ref - qdot)``.
        grid: the C-space grid the frames are rasterised on.
        obstacle: the C-obstacle.
        delta_t: time (s) between two frames told to the C-force.
        inflate: growth (rad) of the ellipse when rasterised (0: cells whose
            centre is inside).
        flip_probability: sensor noise: each cell on the obstacle's boundary
            flips with this probability in every frame.
        seed: seed of the noise.
        K_S: gain of the static term (rad/s^2 per unit of ``1/d``).
        radius: cut-off radius of the C-forces (rad).
        K: gain of each method's velocity term, by method name.
        options: further keyword arguments of each method's constructor.
        reversal_speed: hysteresis of ``direction_changes`` (rad/s); default
            5 % of ``max_speed``.
    """

    name: str
    start: NDArray[np.float64]
    target: NDArray[np.float64]
    grid: CGrid
    obstacle: EllipseObstacle
    tolerance: float = 0.02
    time_limit: float = 20.0
    dt: float = 0.005
    max_speed: float = 1.0
    max_acceleration: float = 5.0
    kp: float = 2.0
    kd: float = 5.0
    delta_t: float = 0.1
    inflate: float = 0.0
    flip_probability: float = 0.0
    seed: int = 0
    K_S: float = 0.01
    radius: float = 0.5
    K: dict[str, float] = field(default_factory=dict)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    reversal_speed: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("start", "target"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if v.size != 2 or not np.all(np.isfinite(v)):
                raise InvalidInputError(
                    f"{name} must be 2 finite numbers (rad), got {getattr(self, name)!r}"
                )
            set_(self, name, v)
        if self.grid.ndim != 2:
            raise InvalidInputError(
                f"the simulator needs a 2-D grid, got {self.grid.ndim} dimensions"
            )
        positive = (
            "tolerance",
            "time_limit",
            "dt",
            "max_speed",
            "max_acceleration",
            "kp",
            "kd",
            "delta_t",
            "radius",
        )
        for name in positive:
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0:
                raise InvalidInputError(
                    f"{name} must be positive and finite, got {getattr(self, name)!r}"
                )
            set_(self, name, v)
        for name in ("inflate", "K_S"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise InvalidInputError(f"{name} must be non-negative and finite, got {v}")
            set_(self, name, v)
        if not 0 <= self.flip_probability <= 1:
            raise InvalidInputError(
                f"flip_probability must lie in [0, 1], got {self.flip_probability}"
            )
        if self.delta_t < self.dt:
            raise InvalidInputError(
                f"delta_t ({self.delta_t} s) must be at least the control period dt ({self.dt} s)"
            )
        unknown = set(self.K) - set(METHODS)
        if unknown:
            raise InvalidInputError(
                f"K names unknown methods {sorted(unknown)}; methods: {', '.join(METHODS)}"
            )

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def with_obstacle_speed(self, speed: float) -> Scenario:
        """A copy whose obstacle moves at ``speed`` (rad/s), same line, same pose at ``t_ref``."""
        ob = self.obstacle
        v = np.linalg.norm(ob.velocity)
        if v == 0 and ob.speed == 0:
            raise InvalidInputError(
                f"scenario {self.name!r} has a static obstacle: its speed cannot be scaled"
            )
        vel = ob.velocity * (speed / v) if v > 0 else ob.velocity
        wp_speed = speed if ob.speed > 0 else 0.0
        return self.replace(obstacle=dataclasses.replace(ob, velocity=vel, speed=wp_speed))

    def make_force(self, method: str) -> CForce:
        """The C-force ``method`` (static, cog, md or pd) with this scenario's gains."""
        if method not in METHODS:
            raise InvalidInputError(f"unknown method {method!r}; methods: {', '.join(METHODS)}")
        kwargs: dict[str, Any] = {"K_S": self.K_S, "radius": self.radius}
        if method != "static":
            kwargs["K"] = self.K.get(method, 0.0)
        kwargs.update(self.options.get(method, {}))
        return METHODS[method](self.grid, **kwargs)


def load_scenario(source: str | Path) -> Scenario:
    """A scenario by shipped name (``static``, ``moving``) or from a TOML file path."""
    path = scenario_path(source)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"scenario file {path} is not valid TOML: {exc}") from exc
    return scenario_from_dict(data, default_name=path.stem)


def scenario_path(source: str | Path) -> Path:
    """Path of a scenario: a shipped name resolves under ``models_dir()/scenes/sim2d``."""
    from cforce.resources import models_dir

    folder = models_dir() / "scenes" / "sim2d"
    text = str(source)
    if "/" not in text and not text.endswith(".toml"):
        candidate = folder / f"{text}.toml"
        if candidate.is_file():
            return candidate
        shipped = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
        raise ModelError(
            f"no shipped scenario named {text!r}; shipped: {shipped}, or give a TOML path"
        )
    path = Path(text)
    if not path.is_file():
        raise ModelError(f"scenario file {path} does not exist", name="scenario", path=path)
    return path


def scenario_from_dict(data: dict[str, Any], default_name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from the TOML tables ``task``, ``mobility``, ``controller``,
    ``grid``, ``obstacle``, ``sensing`` and ``cforce`` (see the shipped files)."""
    known = {
        "name",
        "description",
        "task",
        "mobility",
        "controller",
        "grid",
        "obstacle",
        "sensing",
        "cforce",
    }
    unknown = set(data) - known
    if unknown:
        raise ModelError(f"unknown scenario table(s) {sorted(unknown)}; known: {sorted(known)}")

    def table(name: str, keys: set[str], required: set[str] = frozenset()) -> dict[str, Any]:
        t = dict(data.get(name, {}))
        bad = set(t) - keys
        if bad:
            raise ModelError(f"[{name}] has unknown key(s) {sorted(bad)}; known: {sorted(keys)}")
        missing = required - set(t)
        if missing:
            raise ModelError(f"[{name}] lacks the key(s) {sorted(missing)}")
        return t

    task = table("task", {"start", "target", "tolerance", "time_limit", "dt"}, {"start", "target"})
    mob = table("mobility", {"max_speed", "max_acceleration"})
    ctl = table("controller", {"kp", "kd", "reversal_speed"})
    g = table("grid", {"lower", "upper", "shape"}, {"lower", "upper", "shape"})
    ob = table(
        "obstacle",
        {"center", "axes", "angle", "velocity", "angular_velocity", "waypoints", "speed", "t_ref"},
        {"center", "axes"},
    )
    sen = table("sensing", {"delta_t", "inflate", "flip_probability", "seed"})
    cf = dict(data.get("cforce", {}))
    K: dict[str, float] = {}
    options: dict[str, dict[str, Any]] = {}
    for method in METHODS:
        sub = cf.pop(method, None)
        if sub is None:
            continue
        if not isinstance(sub, dict):
            raise ModelError(f"[cforce.{method}] must be a table, got {sub!r}")
        sub = dict(sub)
        if "K" in sub:
            K[method] = float(sub.pop("K"))
        options[method] = sub
    bad = set(cf) - {"K_S", "radius"}
    if bad:
        raise ModelError(
            f"[cforce] has unknown key(s) {sorted(bad)}; "
            f"known: K_S, radius, and tables {list(METHODS)}"
        )
    return Scenario(
        name=str(data.get("name", default_name)),
        grid=CGrid(g["lower"], g["upper"], g["shape"]),
        obstacle=EllipseObstacle(**ob),
        K=K,
        options=options,
        **task,
        **mob,
        **ctl,
        **sen,
        **cf,
    )


@dataclass
class SimResult:
    """One simulated run, with its trajectory, forces, frames and metrics.

    Attributes:
        scenario: the scenario run.
        method: the C-force used (static, cog, md, pd).
        t: control instants (s), shape ``(n,)``.
        q, qdot, qddot: configuration (rad), velocity (rad/s) and applied
            acceleration (rad/s^2) at each instant, shape ``(n, 2)``
            (``qddot[k] = (qdot[k+1] - qdot[k]) / dt``, after both limits; the
            last row repeats the one before).
        force: the C-force ``F_R`` (rad/s^2) at each instant, shape ``(n, 2)``.
        clearance: signed distance (rad) from ``q`` to the true ellipse.
        frame_times: the instants (s) frames were told to the C-force, ``(m,)``.
        frame_poses: the true obstacle pose at each frame: ``(x, y, angle)``, ``(m, 3)``.
        frames: the rasterised frames (with noise), shape ``(m, *grid.shape)``.
        collided, reached: how the run ended (both false: time limit).
        time_to_target: time (s) the target was reached, ``None`` if not.
    """

    scenario: Scenario
    method: str
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qdot: NDArray[np.float64]
    qddot: NDArray[np.float64]
    force: NDArray[np.float64]
    clearance: NDArray[np.float64]
    frame_times: NDArray[np.float64]
    frame_poses: NDArray[np.float64]
    frames: NDArray[np.bool_]
    collided: bool
    reached: bool
    time_to_target: float | None

    @property
    def min_clearance(self) -> float:
        """Least signed distance (rad) to the true ellipse over the run."""
        return float(self.clearance.min())

    @property
    def path_length(self) -> float:
        """Length (rad) of the travelled path."""
        return float(np.sum(np.linalg.norm(np.diff(self.q, axis=0), axis=1)))

    @property
    def smoothness(self) -> float:
        """Integrated squared jerk (rad^2/s^5); lower is smoother (see the module docstring)."""
        if len(self.t) < 3:
            return 0.0
        acc = self.qddot[:-1]
        jerk = np.diff(acc, axis=0) / self.scenario.dt
        return float(np.sum(jerk**2) * self.scenario.dt)

    @property
    def direction_changes(self) -> int:
        """Velocity-component sign reversals beyond the hysteresis band (module docstring)."""
        eps = self.scenario.reversal_speed
        eps = 0.05 * self.scenario.max_speed if eps is None else eps
        return sum(count_reversals(self.qdot[:, k], eps) for k in range(self.q.shape[1]))

    def metrics(self) -> dict[str, Any]:
        """The figures printed by ``cforce sim2d --json``."""
        return {
            "scenario": self.scenario.name,
            "method": self.method,
            "collided": self.collided,
            "reached": self.reached,
            "time_to_target": self.time_to_target,
            "min_clearance": self.min_clearance,
            "path_length": self.path_length,
            "smoothness": self.smoothness,
            "direction_changes": self.direction_changes,
        }

    def plot(self, path: str | Path) -> Path:
        """Save the run as an image: trajectory, obstacle at each frame (dashed), forces."""
        from cforce.plotting.sim2d import plot_runs

        return plot_runs([self], path)


def count_reversals(v: NDArray[np.float64], eps: float) -> int:
    """Sign flips of ``v`` between values beyond ``+-eps`` (values inside the band are ignored)."""
    s = np.sign(v[np.abs(v) > eps])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def add_noise(frame: NDArray[np.bool_], p: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Flip each boundary cell (occupied next to free, or the reverse) with probability ``p``."""
    if p == 0:
        return frame
    from scipy import ndimage

    boundary = ndimage.binary_dilation(frame) & ~ndimage.binary_erosion(frame)
    flips = boundary & (rng.random(frame.shape) < p)
    return frame ^ flips


def simulate(
    scenario: Scenario | str | Path, method: str = "static", force: CForce | None = None
) -> SimResult:
    """Run ``scenario`` with the C-force ``method`` (or a ready ``force`` object).

    Frame ``k`` is observed at the first control instant at or after
    ``k delta_t`` (exactly at it when ``delta_t`` is a multiple of ``dt``);
    between frames the last one holds.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    cforce = sc.make_force(method) if force is None else force
    if cforce.grid != sc.grid:
        raise InvalidInputError(
            f"the force's grid {cforce.grid!r} is not the scenario's {sc.grid!r}"
        )
    rng = np.random.default_rng(sc.seed)
    n_max = int(np.floor(sc.time_limit / sc.dt + 1e-9))
    next_frame = 0.0
    q, qd = sc.start.copy(), np.zeros(2)
    ts, qs, qds, qdds, fs = [], [], [], [], []
    frame_times, frame_poses, frames = [], [], []
    collided = reached = False
    t_reach = None
    ob = sc.obstacle
    for k in range(n_max + 1):
        t = round(k * sc.dt, 12)
        if t >= next_frame - 1e-9 * sc.dt:
            next_frame += sc.delta_t
            frame = add_noise(ob.rasterise(sc.grid, t, sc.inflate), sc.flip_probability, rng)
            cforce.observe(frame, t)
            c, a = ob.pose(t)
            frame_times.append(t)
            frame_poses.append([c[0], c[1], a])
            frames.append(frame)
        F = cforce.force(q, qd, t)
        e = sc.target - q
        v_ref = sc.kp * e
        nv = np.linalg.norm(v_ref)
        if nv > sc.max_speed:
            v_ref *= sc.max_speed / nv
        u = sc.kd * (v_ref - qd) + F
        nu = np.linalg.norm(u)
        if nu > sc.max_acceleration:
            u *= sc.max_acceleration / nu
        ts.append(t)
        qs.append(q.copy())
        qds.append(qd.copy())
        fs.append(F)
        if bool(ob.contains(q, t)[0]):
            collided = True
            break
        if np.linalg.norm(e) <= sc.tolerance:
            reached, t_reach = True, t
            break
        if k == n_max:
            break
        qd_next = qd + u * sc.dt
        nv = np.linalg.norm(qd_next)
        if nv > sc.max_speed:
            qd_next *= sc.max_speed / nv
        qdds.append((qd_next - qd) / sc.dt)  # the acceleration actually applied
        qd = qd_next
        q = q + qd * sc.dt
    t_arr = np.array(ts)
    q_arr = np.array(qs)
    qdd = np.array(qdds + ([qdds[-1]] if qdds else [np.zeros(2)]))
    return SimResult(
        scenario=sc,
        method=method if force is None else type(force).__name__,
        t=t_arr,
        q=q_arr,
        qdot=np.array(qds),
        qddot=qdd,
        force=np.array(fs),
        clearance=ob.signed_distance(q_arr, t_arr),
        frame_times=np.array(frame_times),
        frame_poses=np.array(frame_poses),
        frames=np.array(frames),
        collided=collided,
        reached=reached,
        time_to_target=t_reach,
    )


def compare(
    scenario: Scenario | str | Path, methods: ArrayLike = tuple(METHODS)
) -> dict[str, SimResult]:
    """Run ``scenario`` with each method; results by method name."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    return {m: simulate(sc, m) for m in list(methods)}
