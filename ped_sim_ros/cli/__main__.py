"""``python -m ped_sim_ros.cli ARGS`` = ``ped-sim ARGS``."""
import sys

from ped_sim_ros.cli.main import main

sys.exit(main())
