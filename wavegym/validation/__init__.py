"""Validation against the Kobe University wave-basin experiment (the reference paper).

* :mod:`.table5` - Table 5's 18 regular-wave cases x tier x dp through the
  planner, per-case results, CSV and Markdown tables;
* :mod:`.cache` - the resumable per-case JSON cache (keyed by case + code version);
* :mod:`.sweep` - running many cases: local process pool, serial, or Dask distributed;
* :mod:`.convergence` - amplitude, mean level and decay per wavelength against
  dp, and the hydrostatic check of a still tank;
* :mod:`.sph_checks` - the SPH tank against hydrostatics, a dam-break experiment
  and linear theory (the numbers of docs/sph-physics.md);
* :mod:`.charts` - error against cost, throughput against particle count;
* :mod:`.window` - the coupled window's incident wave against the linear tier, and its reflection;
* :mod:`.cli` - ``wavegym validate ...``.
"""
