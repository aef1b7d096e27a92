# Lane formation in counterflow [HMS94] Fig. 2, [HM95]: a periodic corridor 50 x 10 m
# (walls at y = 0 and y = 10, x wraps around) with 75 walkers walking east and 75 west,
# density 0.3 /m^2. Validation P1 of docs/physics.md: lanes measured by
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
social_force: {}
  # The package defaults (the set chosen by the search of docs/results.md, "One
  # parameter set"; sim_node's defaults too). With them this corridor forms lanes:
  # band index Y 0.55, Rex-Loewen Phi 0.34 over 60-180 s, 4 seeds (criteria 0.5 / 0.3;
  # no-repulsion control 0.33 / 0.09). With the [HM95] values (preset: hm95, step time
  # 2 s) there are no lanes (0.39 / 0.15).
flows:
  - name: east
    # The whole corridor, 0.3 m off the walls (the wall force there is
    # U0/R exp(-0.3/R) = 5 m/s^2 with R = 0.1 m, so nobody starts in the steep part
    # of Eq4).
    source: {rect: [0, 0.3, 50, 9.7]}
    direction: [1, 0]
    initial: 75
  - name: west
    source: {rect: [0, 0.3, 50, 9.7]}
    direction: [-1, 0]
    initial: 75
