# The paper's building workshop (Tang et al., section 4.1, Figs. 5, 10, 12).
# World frame = the paper's global frame: reflector l1 at the origin, +x towards l2, z up.
# Sources: reflectors = Table 2, optimized columns (taken as ground truth);
#          stations   = Table 3, truth columns (the robot's target poses);
#          plan       = 10.2 m x 4.96 m (section 4.1), placed so that every station lies inside
#                       and every reflector outside (assumption: the paper gives no placement).
# Everything else is an assumption, explained in worlds/README.md.
name: paper_installed
description: >-
  The paper workshop (worlds/paper_workshop.yaml) with three reflectors a crew sets up during
  the build (issue 28): not in the survey, standing from S8 on (so the robot has S8 and S9 to
  learn them before the walls close S10-S15 in), where S10-S15 (closed in by U8, U10, U11, U7)
  still see them and out of the arm's sweep at every station from S8 on. Run with
  --refine-map: the robot learns them before it trusts them.

robot:
  model: ../models/robot/robot.xml
  footprint_m: [2.4, 1.4]        # paper section 4.1
  arm_base_xy_m: [0.2, 0.0]      # A1 axis in the base frame (robot model)
  reach_m: [0.9, 2.7]            # nozzle-down reach from A1 is 2.78 m at floor level (IK, models/robot)
  clearance_m: 0.1

scanner:                          # two P+F R2000 (datasheet: 10-50 Hz, up to 25200 samples)
  height_m: 0.40                  # scan plane above the floor (assumption)
  samples: 3600                   # 0.1 deg resolution (paper section 2.3.1)
  rate_hz: 50
  range_min_m: 0.1
  range_max_m: 30.0
  range_sigma_m: 0.005            # assumption: no public range-noise figure for the R2000
  intensity:
    r_ref_m: 4.0
    range_exponent: 0.5
    incidence_exponent: 0.8       # film echo halves near 60-70 deg incidence (datasheet note)
    noise_rel: 0.05
    threshold: 1200

reflector_defaults:
  diameter_m: 0.08                # assumption (typical cylindrical navigation reflector)
  height_m: 1.2
  reflectivity: 1.0               # high-reflective film

reflectors:
  - {id: l1, xy: [0.0000, 0.0000], side: gauge}
  - {id: l2, xy: [2.6760, 0.0000], side: gauge}
  - {id: l3, xy: [6.2490, 1.1350], side: left}
  - {id: l4, xy: [6.6300, 7.9790], side: left}
  - {id: l5, xy: [6.9860, 9.9560], side: left}
  - {id: l6, xy: [4.2840, 13.9540], side: left}
  - {id: l7, xy: [0.3780, 12.1500], side: left}
  - {id: l8, xy: [-0.9350, 6.8230], side: left}
  - {id: l9, xy: [-1.1860, 2.8220], side: left}
  # set up when the robot arrives at S8 (assumption: poles on the floor). n1 against U7's
  # inner face; n2 north of the U11/U12 line, seen through the 0.7 m gap between them; n3 west
  # of the U5/U8 line, seen through the gap between U5 and U8. Each is at least 0.8 m from
  # the arm's sweep (the plan area between A1 and the unit, twin.building.reflectors.arm_fan)
  # of every station from S8 on, and clear of their footprints. (The first version stood n2
  # against U10's face from S10 on: 0.05 m inside S10's sweep, the arm hit it, 12-14 ticks.)
  - {id: n1, xy: [5.4400, 8.5000], side: left, surveyed: false, installed_at: S8}
  - {id: n2, xy: [3.0500, 12.1000], side: left, surveyed: false, installed_at: S8}
  - {id: n3, xy: [0.6000, 7.1000], side: left, surveyed: false, installed_at: S8}

survey:
  sigma_m: 0.01                   # tape / laser distance meter over up to 15 m (assumption)
  sigma_rel: 0.0
  gauge: [l1, l2]

plan:
  origin_m: [0.90, 1.43]
  size_m: [4.96, 10.2]

walls:
  thickness_m: 0.12
  layer_height_m: 0.05
  height_m: 1.0                   # above the 0.40 m scan plane: printed walls block reflectors
  reflectivity: 0.08

units:
  - {id: U1, type: straight, start: [2.0, 2.0], end: [2.0, 3.3]}
  - {id: U2, type: arc, center: [4.0, 3.4], radius_m: 1.5, start_deg: -15, end_deg: 50}
  - {id: U3, type: t_shaped, start: [1.3, 3.6], end: [1.3, 5.1], stem_m: -0.8}
  - {id: U4, type: straight, start: [2.6, 1.49], end: [4.4, 1.49]}
  - {id: U5, type: i_shaped, start: [1.2, 5.5], end: [1.2, 7.0], flange_m: 0.4}
  - {id: U6, type: triangular, vertices: [[5.0, 4.9], [5.7, 4.9], [5.7, 6.4]]}
  - {id: U7, type: straight, start: [5.6, 8.0], end: [5.6, 9.0]}
  - {id: U8, type: arc, center: [2.6, 8.7], radius_m: 1.45, start_deg: 160, end_deg: 200}
  - {id: U9, type: straight, start: [2.2, 5.8], end: [2.2, 6.9]}
  - {id: U10, type: t_shaped, start: [1.2, 9.9], end: [1.2, 11.1], stem_m: -0.6}
  - {id: U11, type: straight, start: [1.3, 11.57], end: [2.7, 11.57]}
  - {id: U12, type: straight, start: [3.4, 11.57], end: [4.6, 11.57]}
  - {id: U13, type: triangular, vertices: [[4.75, 10.6], [5.7, 10.6], [5.7, 11.35]]}
  - {id: U14, type: arc, center: [3.5, 9.9], radius_m: 2.0, start_deg: -10, end_deg: 12}
  - {id: U15, type: straight, start: [5.6, 6.75], end: [5.6, 7.65]}

stations:                          # Table 3 truth columns; heading 90 deg (assumption)
  - {id: S1, xy: [3.3520, 3.8559], yaw_deg: 90, unit: U1}
  - {id: S2, xy: [4.0071, 3.8113], yaw_deg: 90, unit: U2}
  - {id: S3, xy: [3.4847, 4.1420], yaw_deg: 90, unit: U3}
  - {id: S4, xy: [4.3692, 2.8736], yaw_deg: 90, unit: U4}
  - {id: S5, xy: [3.0748, 6.0457], yaw_deg: 90, unit: U5}
  - {id: S6, xy: [3.9835, 5.3892], yaw_deg: 90, unit: U6}
  - {id: S7, xy: [4.3922, 8.0471], yaw_deg: 90, unit: U7}
  - {id: S8, xy: [2.2084, 8.5090], yaw_deg: 90, unit: U8}
  - {id: S9, xy: [3.1163, 7.2731], yaw_deg: 90, unit: U9}
  - {id: S10, xy: [3.0514, 9.2723], yaw_deg: 90, unit: U10}
  - {id: S11, xy: [2.7367, 9.9752], yaw_deg: 90, unit: U11}
  - {id: S12, xy: [3.1856, 9.7129], yaw_deg: 90, unit: U12}
  - {id: S13, xy: [3.7456, 10.0096], yaw_deg: 90, unit: U13}
  - {id: S14, xy: [3.5500, 9.4053], yaw_deg: 90, unit: U14}
  - {id: S15, xy: [3.6647, 7.8313], yaw_deg: 90, unit: U15}

home: {xy: [3.0, 3.0], yaw_deg: 90}
