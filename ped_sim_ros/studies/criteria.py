"""Pass criteria of the experiments and the parameter search (docs/physics.md, Validation, with
the changes argued in docs/results.md). They judge a parameter set; the tests
(test/test_phenomena.py) use shorter runs with their own, spread-based thresholds.
"""
LANES_MIN_Y = 0.5      # band index, mean 60-180 s; no-repulsion control: 0.28
LANES_MIN_PHI = 0.3    # Rex-Loewen Phi, same window; control: 0.06
DOOR_MIN_PASSINGS = 30  # of 100 walkers in 120 s through the 1 m door
DOOR_MIN_REVERSALS = 2
DOOR_MAX_Z = -2.0       # runs test z, mean over seeds (clustered passings)
ROUND_MIN_RATIO = 0.8   # correlation time of Omega / dwell time; controls <= 0.51
FD_MAX_ERR = 0.20       # |v / v_Weidmann - 1| for nominal densities <= 1.5 /m^2
FD_MAX_ERR_HIGH = 0.35  # ... at 2 /m^2 (soft potential, docs/physics.md, Limits)
BN_RANGE = (1.2, 2.0)   # specific flow J/b, persons/(m s), at b = 1.2 and 2.0 m
