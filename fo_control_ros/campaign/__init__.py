"""The experiment engine: campaigns, variants, executors, tuning studies and their report
(ROS-free). The robustness table (fo_control_ros/robustness/) is built on it.

A cell is spec -> (scenario, controller) -> RunResult -> one metrics row: the scenario from
simulation.perturbations (maneuvers and named perturbations, as data) or a campaign's scenario
files, the controller from a parameter file and named overlays (variants.py), the row from the one
reduction RunResult.summary (result.reduce_run).

    spec.py      campaign files (sim/campaigns/*.yaml) -> cell specs, each keyed by a hash
    variants.py  variants 'controller[@file][+overlay...]': named configuration overlays
    cell.py      one cell = one offline run with simulation.runner.run, reduced to a result row
    executor.py  map cells in-process, on a process pool or on Dask
    store.py     rows in DIR/results.parquet, written incrementally, resumable
    engine.py    campaign cells on Dask distributed (embedded LocalCluster or a scheduler)
    tune.py      Optuna studies per controller (TPE or random search), trials on the Dask workers
    report.py    heatmaps (the one heatmap), box plots, worst cells' time series, one HTML
"""
