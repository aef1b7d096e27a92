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
social_force:
  # The calibrated set of docs/results.md ("One parameter set"): [HM95] values except
  # these four. With them this corridor forms lanes (band index Y 0.57, Rex-Loewen
  # Phi 0.35 over 60-180 s, 4 seeds; no-repulsion control Y 0.32, Phi 0.09), the door
  # scenario oscillates and the speeds follow Weidmann's curve within 20 % up to
  # 1.75 /m^2. With the [HM95] step time of 2 s there are no lanes (Y 0.36, Phi 0.12).
  step_time: 0.8   # s, ellipse step of Eq7 (s_b = v_b * step_time), not the integration step
  V0: 2.5          # m^2/s^2, pedestrian repulsion (HM95: 2.1)
  c: 0.3           # weight of influences from behind (HM95: 0.5)
  R: 0.1           # m, range of the wall repulsion (HM95: 0.2)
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
