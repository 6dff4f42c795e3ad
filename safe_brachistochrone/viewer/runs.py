"""Run one of the package's experiments and return its replay (``safe-brachistochrone replay``).

:class:`ReplayOf` names them: the closed loop with a person reaching in (MD
C-force, blended law, the shipped task), one column of Table I's clamped
collision, and the arm's safe brachistochrone of the reproduction
(``q = 0`` to ``(0.6, -0.4, 0.8)`` rad under ``sigma |qdot| <= 6 N m/s``).
"""

from __future__ import annotations

import numpy as np

from cforce.choices import Choice
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.run import run_closed_loop
from safe_brachistochrone.experiments.table_i import table1
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone
from safe_brachistochrone.viewer.replay import Replay
from safe_brachistochrone.viewer.sources import (
    closed_loop_replay,
    solution_replay,
    table1_replay,
)

#: The arm's motion of the reproduction's safe brachistochrone, rad, and its bound, N m/s.
ARM_MOVE = ((0.0, 0.0, 0.0), (0.6, -0.4, 0.8))
ARM_K = 6.0


class ReplayOf(Choice):
    """Which experiment a replay is run from."""

    CLOSED_LOOP = "closed-loop"
    TABLE1 = "table1"
    SOLUTION = "solution"

    @classmethod
    def what(cls) -> str:
        return "experiment to replay"


def run_replay(
    kind: ReplayOf | str, quick: bool = False, column: str = "CF-VSTb", progress: bool = False
) -> Replay:
    """Run the experiment ``kind`` (``quick``: its small version) and return its replay.

    ``column`` is Table I's column (one of
    :data:`safe_brachistochrone.experiments.table_i.COLUMNS`); ``progress``
    reports Table I's columns on standard error.
    """
    kind = ReplayOf.parse(kind)
    if kind is ReplayOf.CLOSED_LOOP:
        config = ClosedLoopConfig().quick() if quick else ClosedLoopConfig()
        return closed_loop_replay(run_closed_loop(config, method="md", law="blended"), config)
    if kind is ReplayOf.TABLE1:
        result = table1(columns=[column], progress=progress)
        return table1_replay(result.columns[column], result.setup)
    arm = load_arm()
    q0, qf = (np.array(q) for q in ARM_MOVE)
    problem = SafeBrachistochrone.for_arm(arm, LinearSafety(K_sigma=ARM_K), q0, qf,
                                          N=30 if quick else 100)  # fmt: skip
    return solution_replay(problem.solve(), arm)
