"""Many trials: the result store, sweeps, and the paper's reproduction and calibration targets.

* :mod:`~cohesive_hopper.campaigns.run_config`: :class:`RunConfig`, how a campaign runs its
  trials (backend, executor or scheduler, root seed, batch size, workers, progress, store),
  shared by the sweeps, the targets, the calibration and the command line;
* :mod:`~cohesive_hopper.campaigns.store`: the SQLite result store (a package: schema, results,
  claims, export, files, errors);
* :mod:`~cohesive_hopper.campaigns.sweep`: parameter sweeps on any executor into a store;
* :mod:`~cohesive_hopper.campaigns.campaign`: what the targets share (scenes, figures, CSV and
  PNG writing);
* :mod:`~cohesive_hopper.campaigns.reproduce`: the fig2 / fig3 / supp targets and their reports
  (a package: points, fig2, fig3, paper, goals, report);
* :mod:`~cohesive_hopper.campaigns.pcn`: P_c(N), clogging against the number of droplets (a
  package: points, hazards, figure, report);
* :mod:`~cohesive_hopper.campaigns.calibrate`: the depletion parameters (a, kT) against the
  paper's Supplemental Tables 1 and 2 (a package: candidates, fits, report; the statistics are
  :mod:`cohesive_hopper.analysis.table_fits`).

May import: :mod:`cohesive_hopper.model`, :mod:`cohesive_hopper.engine`,
:mod:`cohesive_hopper.analysis` and :mod:`cohesive_hopper._version` (matplotlib, dask and tqdm
lazily); never render, interactive or the command line (``tests/test_architecture.py``).
"""
