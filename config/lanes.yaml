# Lane formation in counterflow [HMS94] Fig. 2, [HM95]: a periodic corridor 50 x 10 m
# (walls at y = 0 and y = 10, x wraps around) with 75 walkers walking east and 75 west,
# density 0.3 /m^2. Validation P1 of shared/research/physics.md §7: lanes measured by
# the band index Y and the Rex-Loewen order parameter over 60-180 s.
name: lanes
description: >
  Periodic corridor 50 x 10 m, 75 walkers each way placed uniformly: lanes form.
seed: 1
duration: 180
model: social_force
world:
  bounds: [0, 0, 50, 10]
  periodic_x: true
  walls:
    - [[0, 0], [50, 0]]
    - [[0, 10], [50, 10]]
social_force:
  # Ellipse step time of Eq7 (s_b = v_b * step_time), not the integration step.
  # physics.md §8.1: with the 2 s quoted for [HM95] the pilots show no lanes and no door
  # oscillations (Y <= 0.41); 0.4 s, as in later implementations, gives both (Y ~ 0.67).
  step_time: 0.4
flows:
  - name: east
    # The whole corridor, 0.3 m off the walls (the wall force there is still
    # U0/R exp(-0.3/0.2) = 11 m/s^2, so nobody starts in the steep part of Eq4).
    source: {rect: [0, 0.3, 50, 9.7]}
    direction: [1, 0]
    initial: 75
  - name: west
    source: {rect: [0, 0.3, 50, 9.7]}
    direction: [-1, 0]
    initial: 75
