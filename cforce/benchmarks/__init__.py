"""Benchmarks of the paper's Sections II and III: the C-obstacle and the C-forces.

:mod:`~cforce.benchmarks.cobstacle` times Eq. 2 (Section II-A) against a Coal
octree baseline and the naive reference, :mod:`~cforce.benchmarks.fusion` the
several-camera C-obstacle, :mod:`~cforce.benchmarks.forces` the C-forces of
Section III against the loops of :mod:`cforce.testing`. Run them with ``cforce
bench`` (:mod:`cforce.cli.bench`); each reports ratios to a baseline measured in
the same run.
"""

from cforce.benchmarks.kit import median_time

__all__ = [
    "median_time",
]
