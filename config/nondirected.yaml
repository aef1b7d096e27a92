# Non-directed trail system, [HMS94] Fig. 5: 100 active walkers, 5000 time steps,
# triangular lattice 100 x 100, all starting in the middle.
# The paper gives no values for q, T, gamma, D: ours (docs/nondirected.md) give
# D_crit = n q T / [gamma (1 + q n T / V_max)^2] = 0.01 * 1 * 1000 / (1 * 2^2) = 2.5,
# and D = 1.75 = 0.7 D_crit, clearly below it: a system of major and minor trails
# (top-5 % share of the markings 0.67 +- 0.08 over 16 seeds, control 0.068).
#   ped-sim run config/nondirected.yaml --picture out/fig5.png
#   ped-sim sweep-d                       (sweeps D around D_crit with these settings)
name: nondirected
description: >
  Non-directed trail system of the simplified active walker model (HMS94 Fig. 5):
  walkers without destination step towards the strongest marking in their angle of
  view (three forward neighbours) or at random; markings decay with durability T and
  saturate at V_max. Picture: frequency of use, dark = frequently used.
seed: 1
model: active_walker
lattice:
  size: [100, 100]      # sites (W, H), Fig. 5
  n_walkers: 100        # Fig. 5
  steps: 5000           # Fig. 5
  start: center         # "the starting point was in the middle"
  boundary: periodic
  view: 3               # the three forward neighbours (+-60 deg)
  q: 1.0                # marking per walker and step (unit of V)
  T: 1000.0             # durability, steps
  gamma: 1.0            # friction
  D: 1.75               # diffusion constant, a^2/step: 0.7 D_crit
  saturation: 10.0      # V_max = 10 q; without it the walkers condense into a few loops
  spacing: 1.0          # metres per lattice spacing (positions, trail_potential grid)
