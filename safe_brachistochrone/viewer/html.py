"""A :class:`~safe_brachistochrone.viewer.replay.Replay` as one self-contained HTML page.

The scene is built with Meshcat (the optional extra ``viewer``) through
Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer`, recorded by
:class:`~safe_brachistochrone.viewer.recorder.SceneRecorder` and written as
Meshcat's static HTML export with its viewer inlined: no server, no network.

What the page shows, all animated on one time line (a Meshcat animation):

* the arm, its collision geometry from the URDF (the Coal shapes the exact
  distances use), each link coloured by the stiffness of the joint that moves
  it, from blue (the law's softest, ``sigma_range[0]``) to red (its stiffest);
* the person's capsules (skin colour) and static boxes (grey, such as Table I's
  force sensor);
* the depth points the camera observed of the person (green), frame by frame;
* a C-space inset beside the arm: the box of the grid, the configuration's
  path through it (black), the current configuration (a sphere) and the
  occupied C-obstacle cells near it (red) at each snapshot.

Below the scene a slider and a clock: drag to any time. The page's address
may carry the time to show, ``page.html#t=1.5`` (s), which pauses the
animation there, and parts to hide, ``#t=1.5&hide=person,cspace`` (the
groups ``arm``, ``person``, ``obstacles``, ``depth``, ``cspace``), as the
browser test does. Meshcat's own panel (top right,
"Open Controls") has play, pause and its own time scrubber.
"""

from __future__ import annotations

import html
import math
import os
import time
from pathlib import Path

import matplotlib
import numpy as np
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.viewer.recorder import SceneRecorder, static_page
from safe_brachistochrone.viewer.replay import Replay

#: Where the C-space inset's box starts (its corner at the grid's lower limits), m.
INSET_ORIGIN = (-0.25, -0.95, 0.0)
#: The inset's edge, m: the grid's box is scaled to this cube.
INSET_SIDE = 0.45
#: The viewing position, world frame, m (the camera looks at the origin).
CAMERA_POSITION = (1.3, -1.0, 0.9)
#: Where a hidden point cloud is moved, m (beyond the camera's far plane).
AWAY = (0.0, 0.0, -1.0e5)
#: Where a shown point cloud is, m: a micrometre off the origin (see :func:`_add_flipbook`).
HERE = (0.0, 0.0, 1.0e-6)
#: How long a point cloud takes to appear or disappear, in frames (a linear blend).
SWITCH_FRAMES = 1e-3
SKIN = 0xE0AC69
POINTS_GREEN = (0.1, 0.75, 0.2)
CELLS_RED = (0.85, 0.1, 0.1)
INSTALL_HINT = "the 3-D replay needs meshcat: pip install 'safe-coexistence[viewer]'"


def _meshcat():
    """The ``meshcat`` modules, or an :class:`ImportError` that says how to install them."""
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    return meshcat


def stiffness_colour(sigma: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """RGB in [0, 1] of each stiffness (N m/rad), ``coolwarm`` from ``low`` (blue) to ``high``."""
    span = np.where(np.asarray(high) > np.asarray(low), np.asarray(high) - low, 1.0)
    s = np.clip((np.asarray(sigma, dtype=float) - low) / span, 0.0, 1.0)
    return matplotlib.colormaps["coolwarm"](s)[..., :3]


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _add_arm(vis, anim, replay: Replay) -> None:
    """The arm's collision geometry, posed at every frame and coloured by stiffness."""
    arm = load_arm(replay.arm_name)
    geometry = arm.collision_model.copy()
    # The joint that moves each body (-1: fixed to the world, drawn grey, not coloured).
    joints = [int(g.parentJoint) - 1 for g in geometry.geometryObjects]
    colours = None
    if replay.sigma.shape[0]:
        colours = stiffness_colour(replay.sigma, replay.sigma_range[0], replay.sigma_range[1])
    for g, j in zip(geometry.geometryObjects, joints, strict=True):
        g.meshColor = np.array([*colours[0, j], 1.0] if colours is not None and j >= 0
                               else [0.55, 0.55, 0.55, 1.0])  # fmt: skip
    viz = MeshcatVisualizer(arm.model, geometry, geometry)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="arm")
    viz.display(replay.q[0])
    names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in geometry.geometryObjects]
    for k in range(replay.n_frames):
        frame = anim.at_frame(vis, k)
        viz.viewer = frame
        viz.display(replay.q[k])
        if colours is not None:
            for name, j in ((n, j) for n, j in zip(names, joints, strict=True) if j >= 0):
                frame[name]["<object>"].set_property(
                    "material.color", "color", [float(c) for c in colours[k, j]]
                )
    viz.viewer = vis


def _add_person(mc, vis, anim, replay: Replay) -> None:
    """The person's capsules (a cylinder and two spheres each), posed at every frame."""
    g, tf = mc.geometry, mc.transformations
    skin = g.MeshPhongMaterial(color=SKIN)
    along_z = tf.rotation_matrix(math.pi / 2, [1.0, 0.0, 0.0])  # Meshcat's cylinder axis is y
    for i, (r, h) in enumerate(zip(replay.capsule_radius, replay.capsule_half_length, strict=True)):
        node = vis[f"person/capsule_{i}"]
        node["shaft"].set_object(g.Cylinder(2.0 * float(h), float(r)), skin)
        node["shaft"].set_transform(along_z)
        for end, sign in (("top", 1.0), ("bottom", -1.0)):
            node[end].set_object(g.Sphere(float(r)), skin)
            node[end].set_transform(_translation([0.0, 0.0, sign * float(h)]))
        node.set_transform(replay.capsule_pose[0, i])
        for k in range(replay.n_frames):
            anim.at_frame(vis, k)[f"person/capsule_{i}"].set_transform(replay.capsule_pose[k, i])


def _add_boxes(mc, vis, replay: Replay) -> None:
    grey = mc.geometry.MeshPhongMaterial(color=0x808080, opacity=0.8)
    for i, (size, pose) in enumerate(zip(replay.box_size, replay.box_pose, strict=True)):
        vis[f"obstacles/box_{i}"].set_object(mc.geometry.Box([float(x) for x in size]), grey)
        vis[f"obstacles/box_{i}"].set_transform(pose)


def _add_flipbook(mc, vis, anim, replay: Replay, group: str, clouds, times, colour, size) -> None:
    """One point cloud per snapshot, each shown from its time to the next one's.

    A hidden cloud is moved :data:`AWAY`, a shown one sits at :data:`HERE`
    (a position track; each switch takes :data:`SWITCH_FRAMES` of a frame).
    three.js's mixer writes a property only when its value differs from the
    mixer's previous one, which starts as zeros: a track whose value is all
    zeros (or ``false``, for a ``visible`` track) is never written, hence
    ``HERE`` is not exactly the origin.
    """
    frames = [replay.frame_of(t) for t in times] + [replay.n_frames]
    rgb = np.asarray(colour, dtype=np.float32)
    for j, points in enumerate(clouds):
        if not len(points):
            continue
        path = f"{group}/frame_{j}"
        position = np.asarray(points, dtype=np.float32).T
        vis[path].set_object(
            mc.geometry.PointCloud(position, np.tile(rgb[:, None], (1, position.shape[1])),
                                   size=size)
        )  # fmt: skip
        first, last = frames[j], frames[j + 1]
        keys = {0.0: first == 0, float(first): True}
        if first > 0:
            keys[first - SWITCH_FRAMES] = False
        if last < replay.n_frames:
            keys[last - SWITCH_FRAMES], keys[float(last)] = True, False
        vis[path].set_transform(_translation(HERE if first == 0 else AWAY))
        for k, shown in sorted(keys.items()):
            anim.at_frame(vis, k)[path].set_transform(_translation(HERE if shown else AWAY))


def inset_points(replay: Replay, q: np.ndarray) -> np.ndarray:
    """Configurations ``(n, 3)`` (rad) mapped into the C-space inset's cube, world frame (m)."""
    span = np.where(replay.grid_upper > replay.grid_lower, replay.grid_upper - replay.grid_lower, 1)
    unit = (np.asarray(q, dtype=float) - replay.grid_lower) / span
    return np.asarray(INSET_ORIGIN) + INSET_SIDE * unit


def _add_inset(mc, vis, anim, replay: Replay) -> None:
    """The C-space inset: the grid's box, the path, the current configuration, the cells."""
    g = mc.geometry
    centre = np.asarray(INSET_ORIGIN) + INSET_SIDE / 2
    vis["cspace/box"].set_object(
        g.Box([INSET_SIDE] * 3), g.MeshBasicMaterial(color=0x404040, wireframe=True)
    )
    vis["cspace/box"].set_transform(_translation(centre))
    path = inset_points(replay, replay.q).astype(np.float32)
    vis["cspace/path"].set_object(
        g.Line(g.PointsGeometry(path.T), g.LineBasicMaterial(color=0x000000))
    )
    vis["cspace/now"].set_object(g.Sphere(0.012), g.MeshPhongMaterial(color=0x1F77B4))
    vis["cspace/now"].set_transform(_translation(path[0]))
    for k in range(replay.n_frames):
        anim.at_frame(vis, k)["cspace/now"].set_transform(_translation(path[k]))
    clouds = [inset_points(replay, c) for c in replay.cell_frames()]
    _add_flipbook(mc, vis, anim, replay, "cspace/cells", clouds, replay.cell_times, CELLS_RED,
                  INSET_SIDE / 20)  # fmt: skip


def _set_camera(vis) -> None:
    """Look at the origin from :data:`CAMERA_POSITION` (Meshcat's camera frame has y up)."""
    x, y, z = CAMERA_POSITION
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
    vis["/Grid"].set_property("visible", True)


def build_scene(replay: Replay) -> SceneRecorder:
    """Record the whole scene of ``replay`` and its animation (Meshcat commands)."""
    mc = _meshcat()
    recorder = SceneRecorder()
    vis = mc.Visualizer(window=recorder)
    anim = mc.animation.Animation(default_framerate=replay.fps)
    _add_arm(vis, anim, replay)
    if replay.capsule_radius.size:
        _add_person(mc, vis, anim, replay)
    _add_boxes(mc, vis, replay)
    _add_flipbook(mc, vis, anim, replay, "depth", replay.point_frames(), replay.point_times,
                  POINTS_GREEN, 0.02)  # fmt: skip
    if replay.q.shape[1] == 3 and replay.grid_lower.size == 3:
        _add_inset(mc, vis, anim, replay)
    _set_camera(vis)
    vis.set_animation(anim, play=True, repetitions=1)
    return recorder


def _legend(replay: Replay) -> str:
    """The overlay's text: title, colour keys and the stiffness scale (N m/rad)."""
    lo, hi = replay.sigma_range if replay.sigma.shape[0] else (None, None)
    scale = ""
    if lo is not None:
        ends = ", ".join(f"{a:.3g}-{b:.3g}" for a, b in zip(lo, hi, strict=True))
        scale = (
            '<div>joint stiffness <span style="display:inline-block;width:90px;height:10px;'
            'background:linear-gradient(to right,#3b4cc0,#dddddd,#b40426)"></span> '
            f"soft to stiff ({ends} N m/rad per joint)</div>"
        )
    return (
        f"<b>{html.escape(replay.title)}</b>{scale}"
        "<div>person: skin; observed depth points: green; "
        "C-space inset (box): path black, now blue, occupied cells near the arm red</div>"
    )


_SCRIPT = """
var animator = viewer.animator;
var slider = document.getElementById("replay-time");
var clock = document.getElementById("replay-clock");
function replayTime() {
  return animator.actions.length ? animator.actions[0].time : 0;
}
function replaySeek(t) {
  animator.pause();
  animator.seek(t);
  slider.value = t;
  clock.textContent = "t = " + Number(t).toFixed(2) + " s";
  document.body.dataset.replayTime = String(t);
}
slider.addEventListener("input", () => replaySeek(parseFloat(slider.value)));
function tick() {
  if (animator.playing) {
    var t = replayTime();
    slider.value = t;
    clock.textContent = "t = " + t.toFixed(2) + " s";
  }
  requestAnimationFrame(tick);
}
var address = location.hash + "&" + location.search;
var hidden = /[#&?]hide=([A-Za-z_,]+)/.exec(address);
if (hidden) {
  for (const name of hidden[1].split(",")) {
    viewer.scene_tree.find(["meshcat", name]).object.visible = false;
  }
  viewer.set_dirty();
}
var asked = /[#&?]t=([0-9.eE+-]+)/.exec(address);
if (asked) { replaySeek(parseFloat(asked[1])); } else { tick(); }
"""


def replay_html(replay: Replay) -> str:
    """The page (module docstring) of ``replay``, as text.

    Raises:
        ImportError: ``meshcat`` is not installed (the message says how to install it).
    """
    recorder = build_scene(replay)
    step = 1.0 / replay.fps
    overlay = (
        '<div style="position:absolute;top:8px;left:8px;max-width:60vw;font-size:13px;'
        'background:rgba(255,255,255,0.8);padding:6px;border-radius:4px">'
        f"{_legend(replay)}</div>"
        '<div style="position:absolute;bottom:10px;left:10px;right:10px;font-size:13px;'
        'background:rgba(255,255,255,0.8);padding:4px;border-radius:4px">'
        '<span id="replay-clock">t = 0.00 s</span> '
        f'<input id="replay-time" type="range" min="0" max="{replay.duration:.6f}" '
        f'step="{step:.6f}" value="0" style="width:80%"></div>'
    )
    return static_page(recorder.commands(), html.escape(replay.title), overlay, _SCRIPT)


def write_replay(replay: Replay, path: str | os.PathLike) -> Path:
    """Write :func:`replay_html` of ``replay`` to ``path``; return the path."""
    path = Path(path)
    path.write_text(replay_html(replay), encoding="utf-8")
    return path


def write_replay_files(replay: Replay, stem: str | os.PathLike) -> dict:
    """Save ``replay`` as ``stem.npz`` and, when Meshcat is installed, its page ``stem.html``.

    Returns ``{"written", "npz", "html", "bytes", "seconds"}`` (file names, the
    page's size, the time to write both, s), or ``{"written": False, "npz", "reason"}``
    without Meshcat.
    """
    start = time.perf_counter()
    stem = Path(stem)
    npz = replay.save(stem.with_suffix(".npz"))
    try:
        page = write_replay(replay, stem.with_suffix(".html"))
    except ImportError as exc:
        return {"written": False, "npz": npz.name, "reason": str(exc)}
    return {"written": True, "npz": npz.name, "html": page.name,
            "bytes": page.stat().st_size, "seconds": time.perf_counter() - start}  # fmt: skip
