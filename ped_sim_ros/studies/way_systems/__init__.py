"""Way systems between entry points: the planning use of the trail model [HMS94].

"One has to specify the advantage q of using existing trails and to simulate the
expected flows of pedestrians that enter the considered system at certain entry points
with the intention to reach certain destinations" (HMS94, after Eq. V_tot). This
package does that for three entry points at the corners of an equilateral triangle and
four at the corners of a square, and measures the way system that evolves:

* ``geometry``: the entry points, the direct way system (all pairs joined by straight
  lines: 3a, (4 + 2 sqrt 2) a) and the minimal one (Steiner tree: sqrt 3 a,
  (1 + sqrt 3) a);
* ``scenarios``: ``way_system_dict`` / ``way_system_scenario`` (the format of
  config/triangle.yaml and config/square.yaml, written by ``write_way_yaml``): one
  Poisson flow per ordered pair of entries, open ground, trail field on;
* ``depth``: how deep one passage makes a trail, and so the threshold of the network;
* ``network``: length of the trail network = thresholded field -> skeleton (Zhang-Suen
  thinning) -> branches traced and measured as polylines, outside the entry disks;
  lambda = (L - L_St) / (L_dir - L_St): 1 = direct, 0 = minimal;
* ``recorder``: what a run measures as it goes (time-averaged field, share of walker
  steps on trails, closest approach of two walkers, speeds);
* ``run``: ``run_trail_scenario`` runs one on the core (``ScenarioRun`` +
  ``TrailField``) and ``trail_metrics`` measures it;
* ``sweep``: lambda against q (or the attractiveness kappa) over seeds, through the
  studies' executor.

``python -m ped_sim_ros.studies.way_systems sweep|run|bench ...`` runs them from a
shell. Parameter sources: core/params.py; choices of this package are marked [P] and
explained in docs/trails.md.
"""
