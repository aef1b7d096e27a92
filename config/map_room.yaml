# Walls from a Nav2 map instead of segments: the room of maps/room.yaml (20 x 10 m, an
# internal wall at x = 10 with a 1.5 m gap). Bounds are the map's extent. Walkers in
# each half want to reach the far side of the other half, through the gap.
name: map_room
description: >
  Nav2 map input: a 20 x 10 m room (maps/room.yaml, 0.05 m cells) split by a wall with
  a 1.5 m gap; 20 walkers each side plus 0.2/s swap halves.
seed: 1
duration: 120
model: social_force
world:
  map: maps/room.yaml        # relative to this file
social_force: {}   # the package defaults, as in the other bundled scenarios
flows:
  - name: to_right
    source: {rect: [0.5, 0.5, 9.4, 9.5]}
    goals: [{rect: [15, 0.5, 19.5, 9.5]}]
    initial: 20
    rate: 0.2
  - name: to_left
    source: {rect: [10.6, 0.5, 19.5, 9.5]}
    goals: [{rect: [0.5, 0.5, 5, 9.5]}]
    initial: 20
    rate: 0.2
