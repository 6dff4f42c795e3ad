"""The documented public interface is importable, small, and exports nothing private.

The names below are the contract of the design (the ``Public interface``
section of the docs, :doc:`api`): users, the docs and the tests rely on them.
Experiment drivers are reached through their subpackage
(``safe_brachistochrone.experiments``, ``safe_brachistochrone.closed_loop``,
``cforce.sim2d``); test references through ``cforce.testing``.
"""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import cforce
import safe_brachistochrone

DOCUMENTED = {
    "cforce": [
        "PinholeCamera",
        "CGrid",
        "ManipulatorDepthAtlas",
        "render_depth",
        "c_obstacle",
        "depth_clearance",
        "exact_c_obstacle",
        "StaticCForce",
        "COGCForce",
        "MDCForce",
        "PDCForce",
        "load_scene",
        "load_robot",
        "CForceError",
        "InvalidInputError",
        "ModelError",
        "CacheError",
    ],
    "safe_brachistochrone": [
        "load_arm",
        "VSAJoint",
        "SafeBrachistochrone",
        "Solution",
        "LinearSafety",
        "HICSafety",
        "ISO15066Safety",
        "MaxStiffness",
        "MinStiffness",
        "VelocityVST",
        "CForceVST",
        "BlendedVST",
        "SafetyFilter",
        "SafeBrachistochroneError",
        "InvalidInputError",
        "ModelError",
    ],
}
# Drivers and references that must not crowd the top level, with where they live.
ELSEWHERE = {
    "cforce": {
        "c_obstacle_naive": "cforce.testing",
        "simulate": "cforce.sim2d",
        "speed_threshold_sweep": "cforce.sim2d",
        "load_scenario": "cforce.sim2d",
    },
    "safe_brachistochrone": {
        "run_campaign": "safe_brachistochrone.experiments",
        "table1": "safe_brachistochrone.experiments",
        "compare_laws": "safe_brachistochrone.experiments",
        "tradeoff_curve": "safe_brachistochrone.experiments",
        "run_closed_loop": "safe_brachistochrone.closed_loop",
        "ClosedLoopConfig": "safe_brachistochrone.closed_loop",
    },
}
MAX_TOP_LEVEL = 32  # about 25 core names per package, with the error classes


@pytest.fixture(params=[cforce, safe_brachistochrone], ids=lambda m: m.__name__)
def package(request):
    return request.param


def test_documented_names_are_exported(package):
    missing = [n for n in DOCUMENTED[package.__name__] if n not in package.__all__]
    assert missing == []
    for name in DOCUMENTED[package.__name__]:
        assert getattr(package, name) is not None


def test_top_level_is_small_sorted_and_public(package):
    names = package.__all__
    assert len(names) <= MAX_TOP_LEVEL, names
    assert names == sorted(names)
    assert not [n for n in names if n.startswith("_")]
    public = {n for n in dir(package) if not n.startswith("_")}
    submodules = {m.name for m in pkgutil.iter_modules(package.__path__)}
    assert public - submodules == set(names)  # nothing exported by accident


def test_exported_objects_are_the_packages_own(package):
    own = ("cforce", "safe_brachistochrone")
    foreign = [n for n in package.__all__ if not getattr(package, n).__module__.startswith(own)]
    assert foreign == []


def test_drivers_and_references_live_in_their_subpackage(package):
    for name, home in ELSEWHERE[package.__name__].items():
        assert name not in package.__all__, name
        assert hasattr(importlib.import_module(home), name), (name, home)


def _isort_key(name: str) -> tuple[int, str]:
    """ruff's (isort-style) order of ``__all__``: constants, then classes, then the rest."""
    kind = 0 if name.isupper() else 1 if name[:1].isupper() else 2
    return kind, name


def _subpackages(package):
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if info.ispkg:
            yield importlib.import_module(info.name)


@pytest.mark.parametrize("package", [cforce, safe_brachistochrone], ids=lambda m: m.__name__)
def test_every_subpackage_has_a_sorted_face(package):
    for sub in _subpackages(package):
        names = getattr(sub, "__all__", None)
        if names is None:  # a folder of command or benchmark modules, no names of its own
            assert sub.__name__.rsplit(".", 1)[-1] in {"cli", "benchmarks"}, sub.__name__
            continue
        assert names in (sorted(names), sorted(names, key=_isort_key)), sub.__name__
        assert all(hasattr(sub, n) for n in names), sub.__name__
        assert sub.__doc__ and len(sub.__doc__.strip()) > 40, sub.__name__


@pytest.mark.parametrize("package", [cforce, safe_brachistochrone], ids=lambda m: m.__name__)
def test_no_exported_name_hides_a_submodule(package):
    """``from pkg import name`` of a function named like its module would shadow the module
    (``pkg.name`` is then the function): every module stays reachable by its dotted path."""
    for sub in [package, *_subpackages(package)]:
        modules = {m.name for m in pkgutil.iter_modules(sub.__path__)}
        assert modules.isdisjoint(getattr(sub, "__all__", [])), sub.__name__
