# Where to put the reflectors on the paper's workshop (issue 13): only outside the plan and in
# the gaps of the walls, the survey gauge l1, l2 kept, >= 4 visible at every station and phase
# with any one removed (one-out), and every station through the print gate.
#
# Band: 0.3 .. 2.5 m outside the plan (assumption: a site fence 2.5 m out; reflectors closer
# than 0.3 m to the plan edge would stand where formwork and the print bead overhang).
# Wall gaps (read off the units in worlds/paper_workshop.yaml): the 0.7 m opening between U11
# and U12 (y = 11.57), the west line x = 1.2 between U5 / U8 / U10, the east line x = 5.6
# between U15 / U7 / U13, the south line y = 1.49 either side of U4.
name: paper_gaps
description: Reflectors outside the plan and in the wall gaps, gauge kept, k = 4 with one-out, GDOP <= 6, the print gate (predicted protection level within the DIN 18202 tolerance).
base_world: ../worlds/paper_workshop.yaml
candidates:
  regions:
    - {name: west, polygon: [[-1.6, -0.1], [0.6, -0.1], [0.6, 13.93], [-1.6, 13.93]], spacing_m: 0.5}
    - {name: east, polygon: [[6.16, -0.1], [8.36, -0.1], [8.36, 13.93], [6.16, 13.93]], spacing_m: 0.5}
    - {name: south, polygon: [[0.6, -1.1], [6.16, -1.1], [6.16, 1.13], [0.6, 1.13]], spacing_m: 0.5}
    - {name: north, polygon: [[0.6, 11.93], [6.16, 11.93], [6.16, 14.13], [0.6, 14.13]], spacing_m: 0.5}
  lines:
    - {name: gap_U11_U12, points: [[2.85, 11.57], [3.25, 11.57]], spacing_m: 0.2, in_plan: true}
    - {name: gap_west, points: [[1.2, 7.15], [1.2, 9.75]], spacing_m: 0.25, in_plan: true}
    - {name: gap_east, points: [[5.6, 9.15], [5.6, 10.45]], spacing_m: 0.25, in_plan: true}
    - {name: gap_south, points: [[1.0, 1.49], [2.45, 1.49]], spacing_m: 0.25, in_plan: true}
    - {name: gap_south_east, points: [[4.55, 1.49], [5.8, 1.49]], spacing_m: 0.25, in_plan: true}
keep_out:
  plan: true
  stations: true
  corridors: true
fixed: [l1, l2]
requirements:
  k: 4
  one_out: true
  phases: all
  max_gdop: 6.0
  min_spacing_m: 1.0
  matching: {enabled: true}
objective: {kind: count}
optimizer: {time_limit_s: 60}
compare: ../sweeps/paper_layouts.yaml
