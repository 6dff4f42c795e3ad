"""The vision layer of the closed loop: depth camera, sensor, faults, self-filter, C-obstacle.

At every frame instant (30 Hz by default) the scene -- the person and the arm
itself -- is rendered exactly (:func:`cforce.render_depth`), degraded by the
sensor model (:class:`cforce.scene.sensor.DepthSensor`: depth noise, quantisation,
dropouts), passed through the injected faults
(:class:`safe_brachistochrone.closed_loop.faults.FaultInjector`) and queued until its
arrival time (capture time plus latency). On arrival the frame goes to the
:class:`~safe_brachistochrone.closed_loop.faults.PerceptionWatchdog`, the pixels explained
by the arm at its configuration at capture time are removed (the self-filter
of :mod:`cforce.scene.self_filtering`) and Eq. 2 gives the C-obstacle over the atlas's
grid (:func:`cforce.c_obstacle`), which is handed to the C-force.

Invalid pixels. After the self-filter, a sensor's isolated dropouts (``NaN``)
are filled with the nearest (smallest) valid depth among their 3 x 3
neighbours (the arm's own pixels are free by then): a nearer depth
can only add C-obstacle cells, so the fill is conservative; the pixels left
invalid after the fill (holes wider than the window) count as occupied from
the camera on (``invalid="occupied"``).

Conservative fallback (when the watchdog declares perception degraded and
the fallback is enabled):

* a frame with fewer than ``min_usable_fraction`` valid pixels is not used
  (all-invalid frames would make every cell occupied and the C-force lose
  its direction), nor is a frame the watchdog found frozen (a repeated image
  carries no news; the closed loop skips it); the last good C-obstacle is
  held instead;
* usable frames are filled over a 5 x 5 window and compared with the larger
  margin ``eps_fallback``;
* the held C-obstacle is dilated by one cell for every ``dilate_period``
  seconds it has aged, up to ``max_dilation`` cells: the person may have moved.

Memory. The self-filter frees the pixels the arm explains, so a person the
arm itself hides from the camera would vanish from the C-obstacle (the space
behind the arm is grey, in truth). Two memories keep it:

* in the image (``occlusion_memory``): every pixel the arm does not cover
  updates a "last seen" depth; on a pixel the arm covers, that depth is put
  back after the self-filter when it lies beyond the arm's far side (by more
  than the self-filter margin). A hand the arm hides stays where it was last
  seen until its pixels are seen again;
* in C-space (``memory``): the C-obstacle handed to the C-force is the union
  of the C-obstacles of the last ``memory`` seconds (0.5 s by default),
  against flicker at the silhouette's edges, at the price of a trail behind
  a moving person (10 cm at 0.2 m/s).

The atlas is built once per process for a given configuration and cached on
disk (:func:`shared_atlas`), so campaign workers pay for it once.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.ndimage import binary_dilation, generate_binary_structure, minimum_filter

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle
from cforce.geometry.armdepth import ArmDepth
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.scene.self_filtering import self_filter
from cforce.scene.sensor import DepthSensor
from safe_brachistochrone.closed_loop.arm_intervals import LastIntervals
from safe_brachistochrone.closed_loop.faults import FaultInjector, Frame, valid_fraction
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import load_arm


@dataclass(frozen=True)
class PerceptionConfig:
    """The depth camera, the C-space grid and the vision pipeline's parameters (SI units).

    The camera defaults to the shipped default scene's camera
    (``models/scenes/default.toml``: 1.9 m from the workspace, beside the
    table) at half its resolution, 80 x 60 pixels.

    Attributes:
        width, height: image size, pixels.
        fx, fy, cx, cy: intrinsics, pixels.
        position, look_at: camera centre and the point it looks at, m (world).
        grid_shape: cells per joint of the C-space grid over the joint limits.
        eps: safety margin of Eq. 2 beyond the grid's cell footprint, m: the
            margin used is ``eps + cell_footprint(arm, grid)`` (see :func:`cell_footprint`).
        frame_rate: camera frame rate, Hz.
        latency: capture-to-arrival delay, s.
        noise_a, noise_b: sensor noise ``sigma = a + b z^2`` (m, 1/m).
        quantisation: depth step, m.
        dropout_rate: fraction of pixels lost per frame.
        self_filter_margin: depth tolerance of the self-filter, m.
        eps_fallback: the margin beyond the footprint while perception is degraded, m.
        min_usable_fraction: frames with fewer valid pixels are not used while degraded.
        dilate_period: the held C-obstacle grows one cell per this many seconds of age.
        max_dilation: largest dilation of the held C-obstacle, cells.
        memory: the C-obstacle handed on is the union of those of the last
            ``memory`` seconds (0: none), see the module docstring.
        occlusion_memory: on pixels the arm covers, keep the last depth seen
            behind it (module docstring).
    """

    width: int = 80
    height: int = 60
    fx: float = 75.0
    fy: float = 75.0
    cx: float = 39.5
    cy: float = 29.5
    position: tuple[float, float, float] = (-0.8, -0.6, 1.5)
    look_at: tuple[float, float, float] = (0.45, 0.0, 0.35)
    grid_shape: tuple[int, int, int] = (24, 24, 24)
    eps: float = 0.02
    frame_rate: float = 30.0
    latency: float = 0.03
    noise_a: float = 0.0025
    noise_b: float = 0.0025
    quantisation: float = 0.001
    dropout_rate: float = 0.005
    self_filter_margin: float = 0.05
    eps_fallback: float = 0.05
    min_usable_fraction: float = 0.5
    dilate_period: float = 0.25
    max_dilation: int = 2
    memory: float = 0.5
    occlusion_memory: bool = True

    def __post_init__(self) -> None:
        if not (self.frame_rate > 0 and math.isfinite(self.frame_rate)):
            raise InvalidInputError(
                f"frame_rate must be a positive rate (Hz), got {self.frame_rate!r}"
            )
        if not (self.latency >= 0 and math.isfinite(self.latency)):
            raise InvalidInputError(f"latency must be a finite delay >= 0 s, got {self.latency!r}")
        if len(self.grid_shape) != 3 or min(self.grid_shape) < 2:
            raise InvalidInputError(f"grid_shape must be three sizes >= 2, got {self.grid_shape!r}")

    def camera(self):
        """The :class:`cforce.geometry.camera.PinholeCamera`."""
        return PinholeCamera.look_at(
            self.position,
            self.look_at,
            width=self.width,
            height=self.height,
            fx=self.fx,
            fy=self.fy,
            cx=self.cx,
            cy=self.cy,
        )

    def grid(self, model: pin.Model):
        """The :class:`cforce.CGrid` over ``model``'s joint limits."""
        return CGrid(
            model.lowerPositionLimit.copy(), model.upperPositionLimit.copy(), self.grid_shape
        )

    def sensor(self, seed: int):
        """The :class:`cforce.scene.sensor.DepthSensor` (latency handled by the pipeline)."""
        return DepthSensor(
            noise_a=self.noise_a,
            noise_b=self.noise_b,
            dropout_rate=self.dropout_rate,
            quantisation=self.quantisation,
            latency=0.0,
            seed=seed,
        )


_ATLAS_CACHE: dict = {}
_ATLAS_LOCK = threading.Lock()


def shared_atlas(arm_name: str, config: PerceptionConfig, progress: bool = False):
    """The arm's :class:`cforce.ManipulatorDepthAtlas` for ``config``, once per process.

    Kept in a module-level dictionary keyed by ``(arm_name, config)`` (the
    on-disk cache of :meth:`ManipulatorDepthAtlas.build` makes other
    processes fast too). Thread-safe: Dask's threaded workers share it.
    Returns ``(arm, camera, grid, atlas)``.
    """
    key = (
        arm_name,
        config.width,
        config.height,
        config.fx,
        config.fy,
        config.cx,
        config.cy,
        config.position,
        config.look_at,
        config.grid_shape,
    )
    with _ATLAS_LOCK:
        hit = _ATLAS_CACHE.get(key)
        if hit is None:
            arm = load_arm(arm_name)
            cam = config.camera()
            grid = config.grid(arm.model)
            atlas = ManipulatorDepthAtlas.build(
                arm.model, arm.collision_model, cam, grid, progress=progress
            )
            atlas.cell_footprint = cell_footprint(arm, grid)
            hit = _ATLAS_CACHE[key] = (arm, cam, grid, atlas)
        return hit


def cell_footprint(arm, grid, samples: int = 64, seed: int = 0) -> float:
    """How far the arm's far tip moves within half a grid cell, m (largest over sampled cells).

    A cell stands for its centre (:class:`cforce.grid.CGrid`), so a configuration inside a free
    cell can put the arm up to this distance closer to an obstacle than the
    centre is. Eq. 2 with ``eps`` plus this footprint makes the C-obstacle
    cover every configuration whose arm comes within ``eps`` of what is seen
    (to first order: the tip is the arm's fastest-moving point). The tip is
    the end of the last link's collision capsule: the ``tool`` frame plus the
    capsule radius along the link.
    """
    model = arm.model
    data = model.createData()
    frame = model.getFrameId("tool") if model.existFrame("tool") else model.nframes - 1
    radius = max(
        float(getattr(o.geometry, "radius", 0.0)) for o in arm.collision_model.geometryObjects
    )
    half = 0.5 * np.asarray(grid.cell_size)
    rng = np.random.default_rng(seed)
    centres = (
        grid.lower + (rng.integers(0, grid.shape, size=(samples, grid.ndim)) + 0.5) * grid.cell_size
    )

    def tip(q):
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[frame]
        return placement.translation + radius * placement.rotation[:, 0]

    worst = 0.0
    for c in centres:
        p0 = tip(c)
        for signs in itertools.product((-1.0, 1.0), repeat=grid.ndim):
            worst = max(worst, float(np.linalg.norm(tip(c + np.asarray(signs) * half) - p0)))
    return worst


def fill_invalid(depth: np.ndarray, window: int) -> np.ndarray:
    """Invalid pixels (``NaN``/``0``) replaced by the smallest valid depth in a ``window`` square.

    A pixel with no valid neighbour stays ``NaN``. Nearer depths only add
    C-obstacle cells (Eq. 2), so this is conservative.
    """
    d = np.array(depth, dtype=float)
    bad = np.isnan(d) | (d == 0)
    if not bad.any():
        return d
    probe = np.where(bad, np.inf, d)
    near = minimum_filter(probe, size=window, mode="nearest")
    d[bad] = near[bad]
    # a window made only of invalid pixels holds no evidence: the pixel stays invalid
    none_valid = minimum_filter(bad.astype(np.uint8), size=window, mode="nearest").astype(bool)
    d[bad & none_valid] = np.nan
    return d


def dilate(occupied: np.ndarray, cells: int) -> np.ndarray:
    """``occupied`` grown by ``cells`` cells (full 3^N connectivity per step)."""
    if cells <= 0:
        return occupied
    structure = generate_binary_structure(occupied.ndim, occupied.ndim)
    return binary_dilation(occupied, structure=structure, iterations=int(cells))


class DepthPipeline:
    """Camera frames in, C-obstacle frames out, at the camera's rate.

    Args:
        arm: the :class:`safe_brachistochrone.hardware.arm.Arm`.
        cam, grid, atlas: from :func:`shared_atlas`.
        config: the :class:`PerceptionConfig`.
        faults: faults to inject (see :mod:`safe_brachistochrone.closed_loop.faults`).
        seed: seed of the sensor noise and the faults' randomness.
        reference: cast the arm anew for each use in a frame, and render it with the
            person (the obvious path the tests and the benchmark compare the default against).
    """

    def __init__(
        self,
        arm,
        cam,
        grid,
        atlas,
        config: PerceptionConfig,
        faults=(),
        seed: int = 0,
        reference: bool = False,
    ):
        self.arm = arm
        self.cam = cam
        self.grid = grid
        self.atlas = atlas
        self.config = config
        seeds = np.random.SeedSequence(seed).spawn(2)
        self.sensor = config.sensor(int(seeds[0].generate_state(1)[0]))
        self.injector = FaultInjector(faults, rng=np.random.default_rng(seeds[1]))
        self.period = 1.0 / config.frame_rate
        self.next_capture = 0.0
        self._pending: deque[Frame] = deque()
        self._recent: deque = deque()
        self._seen: np.ndarray | None = None
        self._q_at: dict[float, np.ndarray] = {}
        self._data = arm.model.createData()
        self._gdata = pin.GeometryData(arm.collision_model)
        self._shapes = [o.geometry for o in arm.collision_model.geometryObjects]
        # The self-filter's own caster: the atlas's one holds Pinocchio data that
        # threads sharing the atlas (Dask's threaded workers) must not share.
        caster = ArmDepth if reference else LastIntervals
        self.reference = bool(reference)
        self._arm_depth = caster(arm.model, arm.collision_model, cam)
        self.last_good: np.ndarray | None = None
        self.last_good_t: float = -math.inf
        self.captures = 0
        self.render_seconds = 0.0
        self.map_seconds = 0.0

    def arm_primitives(self, q: np.ndarray) -> list:
        """The arm's collision shapes with their world placements at ``q``."""
        pin.forwardKinematics(self.arm.model, self._data, q)
        pin.updateGeometryPlacements(
            self.arm.model, self._data, self.arm.collision_model, self._gdata
        )
        return [(s, pin.SE3(self._gdata.oMg[i])) for i, s in enumerate(self._shapes)]

    def capture_due(self, t: float) -> bool:
        """Whether a frame is captured at time ``t`` (s)."""
        return t >= self.next_capture - 1e-9

    def capture(self, t: float, q: np.ndarray, person) -> None:
        """Image the scene at ``t`` (s): the person's primitives and the arm at ``q`` (rad)."""
        start = time.perf_counter()
        if self.reference:
            clean = render_depth(self.cam, list(person.primitives(t)) + self.arm_primitives(q))
        else:  # the arm's near depth: the self-filter's cast at q (render_depth's arithmetic)
            clean = render_depth(self.cam, person.primitives(t))
            np.minimum(clean, self._arm_depth.intervals(q)[0], out=clean)
        measured = self.sensor.measure(clean)
        self.render_seconds += time.perf_counter() - start
        self.captures += 1
        self.next_capture += self.period
        frame = self.injector.apply(Frame(t, t + self.config.latency, measured))
        self._q_at[t] = np.array(q, dtype=float)
        if frame is not None:
            self._pending.append(frame)

    def arrivals(self, t: float) -> list[Frame]:
        """The frames that have arrived by ``t`` (s), in arrival order."""
        out = []
        if self._pending and any(f.t_arrival <= t for f in self._pending):
            keep = deque()
            for f in sorted(self._pending, key=lambda f: f.t_arrival):
                (out if f.t_arrival <= t else keep).append(f)
            self._pending = keep
        return out

    def c_obstacle(self, frame: Frame, degraded: bool) -> np.ndarray | None:
        """The C-obstacle of ``frame`` (bool, grid shape), or ``None`` if it must not be used.

        ``degraded`` switches to the conservative processing of the module docstring.
        """
        start = time.perf_counter()
        cfg = self.config
        if degraded and valid_fraction(frame.depth) < cfg.min_usable_fraction:
            return None
        q = self._q_at.get(frame.t_capture)
        if q is None:  # a frame older than every recorded capture: nearest recorded one
            q = self._q_at[min(self._q_at, key=lambda s: abs(s - frame.t_capture))]
        # Self-filter first: filling first would spread the arm's own depth onto invalid
        # pixels just off its silhouette, which the filter would then keep.
        depth = self_filter(self._arm_depth, frame.depth, q, margin=cfg.self_filter_margin)
        depth = self._behind_the_arm(depth, frame.depth, q)
        depth = fill_invalid(depth, 5 if degraded else 3)
        eps = (cfg.eps_fallback if degraded else cfg.eps) + getattr(
            self.atlas, "cell_footprint", 0.0
        )
        occ = c_obstacle(self.atlas, depth, eps=eps, invalid="occupied")
        occ = self._remember(occ, frame.t_capture)
        self.map_seconds += time.perf_counter() - start
        if not degraded:
            self.last_good = occ
            self.last_good_t = frame.t_capture
        return occ

    def _behind_the_arm(
        self, filtered: np.ndarray, observed: np.ndarray, q: np.ndarray
    ) -> np.ndarray:
        """Keep what the arm now hides: the last depth seen behind it on each pixel it covers.

        ``filtered`` is the self-filtered image of ``observed`` at ``q``. On a
        pixel the arm explains (freed by the self-filter), the last depth seen
        there while the arm did not cover it is put back if it lies beyond the
        arm's far side by more than the self-filter margin: a hand the arm
        hides stays where it was last seen until the pixel is seen again.
        Every pixel the arm does not cover updates the memory.
        """
        if not self.config.occlusion_memory:
            return filtered
        margin = self.config.self_filter_margin
        near, far = self._arm_depth.intervals(q)
        observed = np.asarray(observed, dtype=float)
        covered = np.isfinite(near)
        explained = covered & (filtered == np.inf) & (observed != np.inf)
        if self._seen is None:
            self._seen = np.full(observed.shape, np.inf)
        visible = ~covered & ~np.isnan(observed) & (observed != 0)
        self._seen[visible] = filtered[visible]
        hidden = explained & np.isfinite(self._seen) & (self._seen > far + margin)
        if not hidden.any():
            return filtered
        out = filtered.copy()
        out[hidden] = self._seen[hidden]
        return out

    def _remember(self, occupied: np.ndarray, stamp: float) -> np.ndarray:
        """``occupied`` united with the C-obstacles of the last ``memory`` seconds."""
        window = self.config.memory
        if window <= 0:
            return occupied
        self._recent.append((stamp, occupied))
        while self._recent and self._recent[0][0] < stamp - window:
            self._recent.popleft()
        out = occupied.copy()
        for _, past in self._recent:
            out |= past
        return out

    def held(self, t: float) -> np.ndarray | None:
        """The last good C-obstacle, dilated for its age at ``t`` (s); ``None`` before any."""
        if self.last_good is None:
            return None
        age = max(t - self.last_good_t, 0.0)
        cells = min(int(age / self.config.dilate_period), self.config.max_dilation)
        return dilate(self.last_good, cells)

    def forget_captures_before(self, t: float) -> None:
        """Drop the recorded configurations of captures older than ``t`` (s)."""
        for s in [s for s in self._q_at if s < t]:
            del self._q_at[s]
