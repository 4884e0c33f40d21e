# Tiny sweep for tests and CI: 2 layouts x 2 seeds = 4 static runs at 720 beams per scan.
name: smoke
description: Paper layout against one extra reflector in the gap of the top wall line; reduced beams.
base_world: ../worlds/paper_workshop.yaml
mode: static
map_source: truth
phases: arrival
seeds: [0, 1]
sampling: {kind: grid}
params:
  layouts:
    - {name: paper}
    - {name: gap_top, add: [{id: g1, xy: [3.05, 11.57]}]}
  scanner_samples: 720
