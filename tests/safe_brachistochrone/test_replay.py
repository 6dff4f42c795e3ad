"""The 3-D replay's record, its file format, and the page Meshcat's scene is written into."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.viewer.html import replay_html
from safe_brachistochrone.viewer.replay import Replay
from safe_brachistochrone.viewer.sources import resample


def small_replay(arm, frames: int = 31) -> Replay:
    """One second of the shipped arm swinging its yaw while softening, a capsule, points, cells."""
    s = np.linspace(0.0, 1.0, frames)[:, None]
    q = np.hstack([-0.9 + 1.8 * s, -0.3 + 0 * s, 0.9 + 0 * s])
    sigma = arm.sigma_max + s * (arm.sigma_min - arm.sigma_max)
    pose = np.tile(np.eye(4), (frames, 1, 1, 1))
    pose[:, 0, :3, 3] = [0.6, 0.0, 0.4]
    points = np.array([[0.6, 0.0, 0.5], [0.6, 0.05, 0.5], [0.6, 0.0, 0.45]])
    return Replay(
        title="test swing", arm_name=arm.name, fps=30.0, q=q, sigma=sigma,
        sigma_range=np.vstack([arm.sigma_min, arm.sigma_max]),
        capsule_radius=np.array([0.05]), capsule_half_length=np.array([0.1]), capsule_pose=pose,
        point_times=np.array([0.0, 0.5]), point_counts=np.array([3, 2]),
        points=np.vstack([points, points[:2]]), cell_times=np.array([0.0]),
        cell_counts=np.array([2]), cells=q[:2], grid_lower=arm.model.lowerPositionLimit.copy(),
        grid_upper=arm.model.upperPositionLimit.copy(),
    )  # fmt: skip


def test_a_replay_survives_its_file(arm, tmp_path):
    replay = small_replay(arm)
    again = Replay.load(replay.save(tmp_path / "r.npz"))
    assert again.title == replay.title and again.arm_name == arm.name and again.fps == 30.0
    for name in ("q", "sigma", "capsule_pose", "points", "cells", "point_counts"):
        np.testing.assert_array_equal(getattr(again, name), getattr(replay, name))
    assert [len(p) for p in again.point_frames()] == [3, 2]
    assert again.duration == pytest.approx(1.0)  # 31 frames at 30 frames/s, float rounding


def test_a_file_that_is_no_replay_is_refused_by_name(tmp_path):
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InvalidInputError, match="other.npz.*no title"):
        Replay.load(other)
    with pytest.raises(InvalidInputError, match="missing.npz"):
        Replay.load(tmp_path / "missing.npz")


def test_inconsistent_arrays_are_refused(arm):
    good = small_replay(arm)
    with pytest.raises(InvalidInputError, match="sigma must have one row per frame"):
        Replay(**{**good.__dict__, "sigma": good.sigma[:5]})
    with pytest.raises(InvalidInputError, match="points: the counts add up to 5, not 4"):
        Replay(**{**good.__dict__, "points": good.points[:4]})
    with pytest.raises(InvalidInputError, match="fps must be positive"):
        Replay(**{**good.__dict__, "fps": 0.0})


def test_resampling_picks_the_nearest_sample():
    t = np.array([0.0, 0.01, 0.04, 0.05, 0.1])
    # Frames at 0, 1/30 (nearest 0.04), 2/30 (0.0667: nearest 0.05), 0.1.
    np.testing.assert_array_equal(resample(t, 30.0), [0, 2, 3, 4])


def test_the_page_is_self_contained_and_holds_the_scene(arm):
    pytest.importorskip("meshcat", reason="the 3-D replay needs the extra 'viewer' (meshcat)")
    page = replay_html(small_replay(arm))
    # Nothing fetched from elsewhere: no script, style or image by address, no network call.
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", page)
    assert "MeshCat.Viewer" in page and "handle_command_bytearray" in page
    # One command per scene element at least: the arm's three links and base, the capsule's
    # three parts, the two point clouds, the inset's box, path and marker, the animation.
    assert len(re.findall(r'^"[A-Za-z0-9+/=]+",?$', page, flags=re.M)) >= 4 + 3 + 2 + 3 + 1
    assert 'max="1.000000"' in page  # the slider spans the replay's second


def test_the_replay_command_writes_a_saved_replay_as_a_page(arm, tmp_path, capsys):
    pytest.importorskip("meshcat", reason="the 3-D replay needs the extra 'viewer' (meshcat)")
    saved = small_replay(arm).save(tmp_path / "r.npz")
    page = tmp_path / "r.html"
    assert main(["replay", str(saved), "--html", str(page), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 31 and out["bytes"] == page.stat().st_size
    assert out["depth_points"] == 5 and out["cells"] == 2


def test_the_replay_command_wants_one_source(tmp_path, capsys):
    assert main(["replay", "--html", str(tmp_path / "x.html")]) == 2
    assert "either a saved replay RESULT or --run" in capsys.readouterr().err
