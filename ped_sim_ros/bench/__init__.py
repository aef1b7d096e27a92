"""``ped-sim bench``: the figures the issues ask for, measured on this machine.

One module per section (``--only``):
  core     ms per step of the social force model in a periodic bidirectional corridor at
           0.5 and 2 walkers/m^2, N = 1,000 / 10,000 / 100,000, one core and all cores;
           steps per second; peak memory (each case in its own process, so the peak RSS
           is that case's alone, numba and numpy included: ``cases``).
  peers    the same corridor in JuPedSim's SocialForceModel and PySocialForce where they
           are installed (``pip install -e .[bench]``), side by side.
  publish  numpy CDR encode + publish vs rclpy message objects (ros/cdr.py).
  trail    step time with the trail field vs without (core/trail.py).
  record   MCAP recorder CPU share and file size (ros/mcap/writer.py).
  node     the ROS node sustaining N walkers at 20 Hz in real time (ros/sim_node.py).
  lattice  the paper's Fig. 5 run (100 walkers, 5000 steps, 100x100).
  sensors  one robot's scan (720 beams) and people cloud at 10 Hz in a crowd of 10,000:
           share of one core (ros/fleet.py, core/sensors.py).
``scenes`` builds the corridor they share, ``report`` runs the sections and prints them.
Timing here, correctness in the tests: no test asserts a time.
"""
