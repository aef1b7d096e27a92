# Roundabout traffic at an intersection [HMS94], [HMFB01]: two corridors 4 m wide
# crossing at the centre of a 40 x 40 m plus-shaped walkable area, four inflows
# (one from each end, to the opposite end) of 0.8 walkers/s each. Validation P3 of
# docs/physics.md, Validation (P3) (rotation order parameter of the walkers inside the
# crossing square, its correlation time against their dwell time).
name: crossing
description: >
  Plus-shaped crossing of two 4 m corridors (40 x 40 m); 0.8 walkers/s from each end
  to the opposite end.
seed: 1
duration: 300
model: social_force
world:
  bounds: [0, 0, 40, 40]
  walls:                     # the four corner walls; the corridor ends stay open
    - [[0, 18], [18, 18], [18, 0]]
    - [[22, 0], [22, 18], [40, 18]]
    - [[40, 22], [22, 22], [22, 40]]
    - [[18, 40], [18, 22], [0, 22]]
social_force:
  # This scenario names its own set: the package defaults give no roundabouts here
  # (correlation time of Omega / dwell time 0.19, 4 seeds, 600 s; docs/results.md "One
  # parameter set" says why). [HM95] with the 0.4 s ellipse step of later
  # implementations gives them (4 seeds: 1.04; without repulsion
  # 0.48, with two flows 0.43), but its dense crowds walk far faster than Weidmann's.
  preset: hm95_step04
flows:
  - name: east
    source: {rect: [0.5, 18.5, 3, 21.5]}
    goals: [{rect: [37.5, 18.2, 40, 21.8]}]
    rate: 0.8
  - name: west
    source: {rect: [37, 18.5, 39.5, 21.5]}
    goals: [{rect: [0, 18.2, 2.5, 21.8]}]
    rate: 0.8
  - name: north
    source: {rect: [18.5, 0.5, 21.5, 3]}
    goals: [{rect: [18.2, 37.5, 21.8, 40]}]
    rate: 0.8
  - name: south
    source: {rect: [18.5, 37, 21.5, 39.5]}
    goals: [{rect: [18.2, 0, 21.8, 2.5]}]
    rate: 0.8
