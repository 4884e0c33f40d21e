# The paper's nine reflectors (Tang et al., Table 2) against variants of the layout, evaluated
# statically at every station and every build phase with a map from a simulated survey.
#
# Only positions are varied. Raising the reflectors does not help: the scan plane (0.40 m) is
# below the wall top (1.0 m), so a printed wall between scanner and reflector blocks the beam
# whatever the reflector's height. What helps is where the reflectors stand: in the gaps of the
# walls, inside the plan (clear of walls and station footprints), or simply more of them.
name: paper_layouts
description: Paper layout vs reflectors in the gaps, inside the plan, moved, more of them, random.
base_world: ../worlds/paper_workshop.yaml
mode: static
map_source: optimized
phases: all                  # every station at every phase: the heatmaps of the report
seeds: [0, 1]
sampling: {kind: grid}
params:
  layouts:
    - {name: paper}
    - name: gap_top            # one reflector in the 0.7 m gap between U11 and U12
      add: [{id: g1, xy: [3.05, 11.57]}]
    - name: inside2            # two reflectors inside the plan, off walls and footprints
      add: [{id: a1, xy: [5.35, 7.2]}, {id: a2, xy: [1.5, 2.0]}]
    - name: inside4_gap        # the two above, the gap, and one in the free corner near U4
      add:
        - {id: a1, xy: [5.35, 7.2]}
        - {id: a2, xy: [1.5, 2.0]}
        - {id: a3, xy: [5.5, 2.2]}
        - {id: g1, xy: [3.05, 11.57]}
    - name: moved_l5           # same count: l5 (1.8 m from l4) moved to the long gap l3..l4
      remove: [l5]
      add: [{id: m5, xy: [6.6, 4.5]}]
    - name: ring13             # four more around the plan, in the gaps of the paper's ring
      add:
        - {id: o1, xy: [6.6, 4.5]}
        - {id: o2, xy: [-0.6, 9.5]}
        - {id: o3, xy: [6.2, 12.6]}
        - {id: o4, xy: [2.2, 14.2]}
    - name: random12           # twelve at random in a band around the plan (gauge l1, l2 kept)
      random:
        count: 10
        regions:
          - {min: [-1.5, 0.8], max: [0.4, 13.5]}
          - {min: [6.3, 0.8], max: [7.5, 13.5]}
          - {min: [0.4, 12.3], max: [6.3, 14.5]}
        min_spacing_m: 1.5
        seed: 11
      add: [{id: l1, xy: [0.0, 0.0]}, {id: l2, xy: [2.676, 0.0]}]
