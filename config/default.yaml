# The README's main job: a short bidirectional corridor with open ends and a pillar in
# the middle. Walkers enter at both ends at about 1 per second, walk to the far end
# and leave; within a minute of simulated time the picture shows lanes and how the
# crowd splits around the pillar.
name: default
description: >
  Corridor 30 x 6 m, open ends, 1 walker/s entering at each end, a round pillar in the
  middle: lanes and obstacle avoidance within a minute.
seed: 1
duration: 60
model: social_force
world:
  bounds: [0, 0, 30, 6]
  walls:
    - [[0, 0], [30, 0]]
    - [[0, 6], [30, 6]]
  obstacles:
    # an octagonal pillar, radius 0.6 m, centred at (15, 3)
    - [[15.6, 3.0], [15.424, 3.424], [15.0, 3.6], [14.576, 3.424],
       [14.4, 3.0], [14.576, 2.576], [15.0, 2.4], [15.424, 2.576]]
social_force: {}   # the package defaults (docs/results.md, "One parameter set")
flows:
  - name: east
    source: {rect: [0.3, 0.5, 2, 5.5]}
    goals: [{rect: [28.5, 0.3, 30, 5.7]}]
    on_arrival: remove
    initial: 8
    rate: 1.0
  - name: west
    source: {rect: [28, 0.5, 29.7, 5.5]}
    goals: [{rect: [0, 0.3, 1.5, 5.7]}]
    on_arrival: remove
    initial: 8
    rate: 1.0
ros:
  publish_rate: 20
  frame_id: map
