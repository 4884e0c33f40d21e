"""Reflector SLAM in the ongoing scene (issue 28): the robot refines its survey map and learns
reflectors set up during the build. Plain numpy/scipy: usable on recorded data.

Choice: a fixed-lag smoother with the MAP KEPT IN THE STATE and the survey as a prior
(:mod:`twin.core.slam.window`), not iSAM2. The map is small (tens of reflectors) and every scan
sees a good part of it, so the information matrix is dense in the map block whatever the
ordering: iSAM2's incremental Bayes tree would re-eliminate the map clique at every scan anyway
and brings its fluid relinearization machinery for little gain. A window of K poses plus M
reflectors is one dense (2M + 3K) system: bounded cost per update (no growth with mission
length), solved by Cholesky, and ``H^-1``'s map block is the map's joint covariance, current
after every update, with no extra marginal recovery. The price is the usual one of
marginalization: the prior is linearized once (at the estimate when a pose leaves the window),
so errors above the noise level at that time stay in it; at 5 mm range noise and a map within
a few cm of the truth those linearization errors are second order (the tests check the map's
NEES).

Factors (:mod:`twin.core.slam.factors`): odometry between consecutive scan instants; reflector
range/bearing observations with the localizer's measurement model (Eq. 19, ranges to the
centre; :mod:`twin.core.trilateration`'s Jacobian); the survey's distances (Eqs. 4-5, 9 of
:mod:`twin.core.mapping`) kept as nonlinear factors. Gauge: l1 and l2 are not in the state,
they stay at their survey positions (Eq. 7's fixed gauge, the same as the map optimization):
the map frame cannot move.

Design frame (how a mission must use it): walls are designed in the map frame, which l1/l2
define, and a refinement moves only the OTHER reflectors' estimates. So a wall already printed
keeps its coordinates, and what is still to print keeps its design coordinates too: the mission
localizes against the refined map (better poses in the same frame) and never re-expresses the
design or re-plans printed walls. Unmapped reflectors (:mod:`twin.core.slam.candidates`) do not
enter the state, and therefore do not steer the pose, until promoted.
"""

from twin.core.slam.backend import LearnedReflector, SlamBackend, SlamConfig, SlamStep
from twin.core.slam.candidates import PromotionConfig

__all__ = ["LearnedReflector", "PromotionConfig", "SlamBackend", "SlamConfig", "SlamStep"]
