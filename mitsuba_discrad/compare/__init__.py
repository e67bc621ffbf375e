"""Comparing discrad with Mitsuba's integrators: references, metrics, method runs, sweeps, charts
and the reports on disk.

Modules, in the order data flows through them:

* :mod:`.references`: cached path-traced reference images (with a per-pixel variance estimate),
  and per-shape path-traced mean radiance for the solver's tests;
* :mod:`.presets`: the method ladders of ``discrad compare`` / ``discrad report``;
* :mod:`.methods`: one timed run of one method (discrad hybrid, ``path``, vertex bake,
  ``ptracer``), writing its EXR and JSON; fresh solves are bound in memory (no PLY written);
* :mod:`.metrics`: RMSE, relMSE, SSIM, FLIP, brightness ratio, error maps;
* :mod:`.sweep`: runs as tasks on a ``dask.distributed`` client, and their aggregation
  (error-versus-time curves, equal-time and equal-error ratios, the crossover);
* :mod:`.charts`: the cheap plot step (matplotlib, Agg), reading JSON only;
* :mod:`.report`: the compute and plot steps of one scene's comparison (``discrad compare``);
* :mod:`.stability`: the stability suite (where each method fails), one module per item;
* :mod:`.index`: the reports' ``README.md`` index, the timings and the full preset's run-time
  estimate (``discrad report``).
"""
