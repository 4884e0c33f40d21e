"""The nominal robot's numbers, one definition: the world schema's defaults, the building
planner's default robot, the CRLB's chassis and the sweep report's fallback read them.

Source: models/robot/robot.xml (its header and the chassis deck box, half sizes 1.2 x 0.7 m);
the arm numbers are the planning limits of worlds/paper_workshop.yaml (assumption: IK reach
2.78 m at floor level less margin).
"""

from __future__ import annotations

#: platform length x width in m (paper section 4.1; robot.xml: chassis deck box 2 x (1.2, 0.7))
FOOTPRINT_M: tuple[float, float] = (2.4, 1.4)
#: A1 (the arm's base axis) in the base frame, m (robot.xml: body arm_base_link pos)
ARM_BASE_XY_M: tuple[float, float] = (0.2, 0.0)
#: horizontal nozzle reach from A1 (min, max) in m (assumption: IK reach 2.78 m less margin)
REACH_M: tuple[float, float] = (0.9, 2.7)
#: free gap kept between the footprint and any wall, m (assumption)
CLEARANCE_M: float = 0.1
