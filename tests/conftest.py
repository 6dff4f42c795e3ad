"""Fixtures shared by the whole suite, each built once per test run, and the suite's markers.

The shipped arm (:func:`safe_brachistochrone.load_arm`), its Pinocchio model and
Coal geometry (:func:`cforce.robot.load_robot`), the default scene and a small
manipulator depth atlas are loaded once per run (session scope). Tests read
them and never change them: a test that needs a modified model builds its own.

Property tests run under a derandomised hypothesis profile (the same examples on
every run); ``HYPOTHESIS_PROFILE=explore`` draws fresh ones.

Markers (declared in ``pyproject.toml``):

* ``slow``: long-running; deselected by default, run with ``pytest -m slow``.
* ``integration``: whole commands, experiments, documentation and packaging.
  Selected by default; ``pytest -m "not integration"`` runs the fast half (the
  unit tests of each model against its reference) alone. The modules listed in
  :data:`INTEGRATION_MODULES` are marked here, so that a test module need not
  say it.
"""

from __future__ import annotations

import os

import pinocchio as pin
import pytest
from hypothesis import settings

from cforce import CGrid, ManipulatorDepthAtlas, PinholeCamera, load_robot, load_scene
from safe_brachistochrone import load_arm

INTEGRATION_MODULES = frozenset(
    {
        "test_bench_cobstacle",
        "test_bench_ocp",
        "test_bench_sim",
        "test_campaign",
        "test_closed_loop",
        "test_compare",
        "test_docs",
        "test_docs_refs",
        "test_examples",
        "test_faults",
        "test_map_command",
        "test_readme",
        "test_replay_browser",
        "test_reproduce",
        "test_simulate_command",
        "test_solve_command",
        "test_table1",
        "test_wheel",
    }
)


# Property tests (hypothesis) draw their examples from a fixed seed, so every run, CI's
# included, sees the same ones; HYPOTHESIS_PROFILE=explore draws new ones each run.
settings.register_profile("derandomized", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "derandomized"))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test of an integration module with ``integration``."""
    for item in items:
        if item.path.stem in INTEGRATION_MODULES:
            item.add_marker(pytest.mark.integration)


@pytest.fixture(scope="session")
def arm():
    """The shipped 3-dof arm: Pinocchio model, Coal geometry, McKibben actuators."""
    return load_arm()


@pytest.fixture(scope="session")
def softarm() -> tuple[pin.Model, pin.GeometryModel]:
    """The shipped arm's kinematics and collision geometry, as cforce loads them."""
    return load_robot("softarm")


@pytest.fixture(scope="session")
def default_scene():
    """The shipped default scene: a 160 x 120 depth camera, a box and a person's arm."""
    return load_scene("default")


@pytest.fixture(scope="session")
def small_camera() -> PinholeCamera:
    """A 64 x 48 camera looking at the arm from its front left."""
    return PinholeCamera.look_at(
        [0.55, -1.75, 1.15],
        [0.45, 0.05, 0.35],
        width=64,
        height=48,
        fx=60.0,
        fy=60.0,
        cx=31.5,
        cy=23.5,
    )


@pytest.fixture(scope="session")
def small_grid(softarm) -> CGrid:
    """A 5 x 4 x 6 grid over the arm's joint limits (uneven sizes catch axis mix-ups)."""
    model, _ = softarm
    return CGrid(model.lowerPositionLimit, model.upperPositionLimit, (5, 4, 6))


@pytest.fixture(scope="session")
def small_atlas(softarm, small_camera, small_grid) -> ManipulatorDepthAtlas:
    """The manipulator depth atlas of the arm on ``small_grid`` seen by ``small_camera``."""
    model, geometry = softarm
    return ManipulatorDepthAtlas.build(model, geometry, small_camera, small_grid, cache_dir=False)
