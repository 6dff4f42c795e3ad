"""The safe brachistochrone (Section IV of the paper, Eq. (1)): the minimum-time motion of
variable-stiffness joints under an injury bound at every instant, as an optimal control
problem solved by CasADi. The plant of one VSA joint or of the arm (:mod:`.plant`,
:mod:`.arm`), its transcription by direct multiple shooting or Hermite-Simpson
collocation (:mod:`.transcription`), the solver options (:mod:`.solver_options`), the cold
solve (:mod:`.solve`, its certificate's linear program in :mod:`.feasibility`), the warm
re-solve from the current state (:mod:`.resolve`, :mod:`.multipliers`), the fine re-check
(:mod:`.recheck`) and the result types (:mod:`.solution`); :class:`SafeBrachistochrone`
(:mod:`.problem`) ties them together.
"""

from .arm import DEFAULT_IMPACT_FRAMES, arm_plant, frame_position
from .modes import Scheme, Solver, SolverProfile, StartKind
from .plant import Plant, joint_plant
from .problem import SafeBrachistochrone
from .recheck import CHECK_TOLERANCES
from .solution import JointState, Solution, WarmStart

__all__ = [
    "CHECK_TOLERANCES",
    "DEFAULT_IMPACT_FRAMES",
    "JointState",
    "Plant",
    "SafeBrachistochrone",
    "Scheme",
    "Solution",
    "Solver",
    "SolverProfile",
    "StartKind",
    "WarmStart",
    "arm_plant",
    "frame_position",
    "joint_plant",
]
