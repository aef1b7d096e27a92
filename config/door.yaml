# Oscillations of the passing direction at a narrow door [HMS94], [HM95]: two rooms
# 10 x 10 m side by side, joined by a 1 m door in a zero-thickness wall at x = 10.
# 50 walkers in each room want to get into the other one. Validation P2 of
# docs/physics.md, Validation (P2) (crossings, reversals, runs test z <= -2).
name: door
description: >
  Two 10 x 10 m rooms joined by a 1 m door at x = 10; 50 walkers each side swap rooms.
seed: 1
duration: 120
model: social_force
world:
  bounds: [0, 0, 20, 10]
  walls:
    - [[0, 0], [20, 0], [20, 10], [0, 10], [0, 0]]   # outer walls
    - [[10, 0], [10, 4.5]]                           # partition below the door
    - [[10, 5.5], [10, 10]]                          # partition above the door
social_force: {}
  # The package defaults, as in lanes.yaml: the 1 m door is passed in bursts of one
  # direction (runs-test z -4.5, 18 reversals, 75 passings in 120 s, 4 seeds); a 3 m
  # door both ways at once (z -0.3). With the paper's ellipse axis (ellipse_axis:
  # desired) and with the [HM95] values fewer walkers pass (docs/results.md).
flows:
  - name: to_right
    source: {rect: [0.5, 0.5, 9.5, 9.5]}       # the left room, 0.5 m off its walls
    goals: [{rect: [14, 0.5, 19.5, 9.5]}]      # the far part of the right room
    on_arrival: remove                         # gone 4 m past the door, as in the pilot
    initial: 50
  - name: to_left
    source: {rect: [10.5, 0.5, 19.5, 9.5]}
    goals: [{rect: [0.5, 0.5, 6, 9.5]}]
    on_arrival: remove
    initial: 50
