"""The trade-off sweep through executors: any Executor gives the same curve as direct solves."""

import concurrent.futures

import numpy as np
import pytest

from safe_brachistochrone import LinearSafety, SafeBrachistochrone, VSAJoint
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments import tradeoff_curve
from safe_brachistochrone.plotting.tradeoff import plot_tradeoff

JOINT = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0
)


def test_curve_through_a_thread_pool_matches_direct_solves(tmp_path):
    bounds = [20.0, 60.0, 1e-3]
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        points = tradeoff_curve(
            JOINT, lambda K: LinearSafety(K_sigma=K), bounds, executor=pool, N=30
        )
    assert [p.bound for p in points] == bounds
    direct = SafeBrachistochrone(JOINT, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=30).solve()
    assert points[1].T == pytest.approx(direct.T, rel=1e-9)
    # A looser bound is never slower; the infeasible one is reported, not raised.
    assert points[0].T > points[1].T and points[0].success and points[1].success
    assert points[2].T == np.inf and points[2].status.startswith("infeasible")
    plot_tradeoff(points, tmp_path / "curve.png", xlabel="K (N m/s)")
    assert (tmp_path / "curve.png").stat().st_size > 1000


def test_default_process_pool_pickles_the_work():
    points = tradeoff_curve(JOINT, lambda K: LinearSafety(K_sigma=K), [60.0], N=20)
    assert points[0].success and 0.2 < points[0].T < 0.4


def test_bad_bounds():
    with pytest.raises(InvalidInputError, match="bounds"):
        tradeoff_curve(JOINT, lambda K: LinearSafety(K_sigma=K), [])


def test_dask_executor_works_the_same():
    distributed = pytest.importorskip("distributed")
    with distributed.Client(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None
    ) as client:
        points = tradeoff_curve(
            JOINT, lambda K: LinearSafety(K_sigma=K), [60.0], executor=client.get_executor(), N=20
        )
    direct = SafeBrachistochrone(JOINT, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=20).solve()
    assert points[0].T == pytest.approx(direct.T, rel=1e-9)
