"""The jobs of the ``twin`` commands as library calls with typed results (the CLI only parses
and prints).

``mission`` runs one closed-loop mission with one map (``twin run``: options checked, video
and bag recorders, report written; or a checkpointed run resumed); ``compare`` is one draw of
the paper's experiment (survey, initial and optimized map, one mission per map, reduction);
``draws`` repeats a compare or a run over seeds S, S+1, ... through the sweep executor;
``summary`` reduces the draws to figures with their spread; ``regress`` pairs two sets of
draws by seed; ``plots`` draws the distributions. ``survey`` builds a world's map (``twin
map``), ``localize`` one pose from a scan file, ``calibrate`` the scanner self-calibration,
``scene`` the scans and stills of the robot placed in the site; ``checks`` the options
checked against a world.
"""

# The jobs run headless: the OpenGL backend (osmesa unless the user chose one) is chosen here,
# before any of them imports mujoco (twin.mission's modules import it before twin.sim).
from twin.sim import gl as _gl  # noqa: F401, E402
