"""The 3-D replay in a real browser: headless Chromium draws the arm, and the arm moves.

Each screenshot opens the page from its file (offline) at a time given in its
address (``#t=...``); a second screenshot at the same time with the arm hidden
(``&hide=arm``) tells the arm's pixels from everything else. Skipped, with the
reason, where Chromium or Meshcat is missing (``.ci/run`` installs both).
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.run import run_closed_loop
from safe_brachistochrone.viewer.html import write_replay
from safe_brachistochrone.viewer.sources import closed_loop_replay

from .test_replay import small_replay

pytest.importorskip("meshcat", reason="the 3-D replay needs the extra 'viewer' (meshcat)")
CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium on this machine (Debian: apt-get install chromium)"
)
SIZE = (640, 480)
#: A pixel belongs to the arm where hiding the arm changes it by more than this (0-255 per
#: channel, summed): well above the software renderer's anti-aliasing noise at edges.
ARM_PIXEL = 60
#: The fewest arm pixels that count as the arm drawn: its links cover about 3000 px at this
#: size (measured); 1200 rules out a stray edge or a marker.
MIN_ARM_PIXELS = 1200


def shoot(page, fragments: list[str], tmp_path) -> list[np.ndarray]:
    """Screenshots of ``page`` opened at ``page#fragment`` in headless Chromium, RGB arrays.

    The browsers run side by side (each takes seconds with the software renderer).
    """
    procs, outs = [], []
    for k, fragment in enumerate(fragments):
        out = tmp_path / f"shot_{k}.png"
        cmd = [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-dev-shm-usage", "--hide-scrollbars",
            "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--virtual-time-budget=1000", f"--user-data-dir={tmp_path / f'profile_{k}'}",
            f"--window-size={SIZE[0]},{SIZE[1]}", f"--screenshot={out}",
            f"{page.resolve().as_uri()}#{fragment}",
        ]  # fmt: skip
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        outs.append(out)
    for proc in procs:
        assert proc.wait(timeout=120) == 0
    return [np.asarray(Image.open(out).convert("RGB"), dtype=int) for out in outs]


def test_chromium_draws_the_arm_and_it_moves(arm, tmp_path):
    page = write_replay(small_replay(arm), tmp_path / "replay.html")
    others = "hide=person,depth,cspace,obstacles"  # what moves besides the arm
    start, end, empty = shoot(
        page, [f"t=0&{others}", f"t=1&{others}", f"t=0&{others},arm"], tmp_path
    )
    arm_start = np.abs(start - empty).sum(axis=2) > ARM_PIXEL
    arm_end = np.abs(end - empty).sum(axis=2) > ARM_PIXEL
    assert arm_start.sum() > MIN_ARM_PIXELS and arm_end.sum() > MIN_ARM_PIXELS
    # The yaw swings 1.8 rad: a good part of the arm's pixels are elsewhere a second later.
    moved = np.logical_xor(arm_start, arm_end).sum()
    assert moved > 0.5 * min(arm_start.sum(), arm_end.sum())


@pytest.mark.slow
def test_a_closed_loop_replay_plays_in_chromium(tmp_path):
    """A real closed-loop run (the quick task): the arm is drawn and moves between two times."""
    config = ClosedLoopConfig().quick()
    replay = closed_loop_replay(run_closed_loop(config, method="md", law="blended"), config)
    page = write_replay(replay, tmp_path / "closed_loop.html")
    others = "hide=person,depth,cspace,obstacles"
    early, late, empty = shoot(
        page, [f"t=0.2&{others}", f"t={replay.duration - 0.2}&{others}", f"t=0&{others},arm"],
        tmp_path,
    )  # fmt: skip
    arm_early = np.abs(early - empty).sum(axis=2) > ARM_PIXEL
    arm_late = np.abs(late - empty).sum(axis=2) > ARM_PIXEL
    assert arm_early.sum() > MIN_ARM_PIXELS and arm_late.sum() > MIN_ARM_PIXELS
    assert np.logical_xor(arm_early, arm_late).sum() > 0.3 * min(arm_early.sum(), arm_late.sum())
