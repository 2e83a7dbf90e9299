"""The paper's Monte Carlo study from one command: ``sins-ukf-study`` (experiments E1-E5, and E6
comparing the library's two formulations).

Experiments are defined in YAML (``params/study_paper.yaml`` holds the paper's configuration,
documented there) and selected by name. The modules, each importing only those above it:

- ``config``: the YAML, its checks, one batch's :class:`~.config.BatchSpec`;
- ``paper``: the paper's numbers that ours are printed beside;
- ``statistics``: per-epoch statistics over the runs, NEES interval, power-law fit, knee rule;
- ``initial``: each batch's start state and P0;
- ``noise_free``: the integration error alone (E4's order of accuracy);
- ``runner``: :class:`~.runner.Study`, simulating the data and running every batch;
- ``figures``, ``comparison`` (E6) and ``report``: the CSVs, PNGs, ``report.md`` and
  ``summary.json``;
- ``cli``: the command line (``python -m sins_ukf_core.study`` runs it).

It stands on the filter (estimator, mechanization, config) and the simulator (``sins_ukf_core.sim``);
no filter module imports it.
"""
