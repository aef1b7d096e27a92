"""Studies: the paper's phenomena and empirical pedestrian data as measured experiments
(``ped-sim experiment NAME``, results page docs/results.md), sweeps and way systems.

One module per experiment: ``lanes``, ``door``, ``crossing``, ``fundamental``,
``bottleneck``, ``param_search`` (experiment "params"), ``trails`` (way systems, built
on the package ``way_systems``) and ``nondirected`` (the lattice model's D sweep,
``ped-sim sweep-d``). Shared: ``scenes`` (the geometry they run on), ``sets`` (parameter
sets), ``criteria`` (pass criteria), ``stats``, ``figures``, ``executor`` (where the
runs go: local processes or a Dask cluster), ``progress``, ``registry`` (experiments by
name), ``page`` (markdown; ``page_pedpy``: the PedPy parts of it) and ``results``
(JSON). The fundamental diagram and the bottleneck measure with PedPy
(trajectories/pedpy_metrics.py, the optional extra ``analysis``). Formulas, sources and
the provisional suite: docs/physics.md (Empirical anchors, Measures, Validation)
([HMS94] = the paper,
[HM95] = Helbing & Molnar 1995, Weidmann 1993, Seyfried et al. 2009, ...).
"""
