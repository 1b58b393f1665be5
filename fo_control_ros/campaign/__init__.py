"""Robustness campaigns, tuning studies and their report (ROS-free).

    spec.py     campaign files (sim/campaigns/*.yaml) -> cell specs, each keyed by a hash
    cell.py     one cell = one offline run with simulation.runner.run, reduced to a result row
    store.py    rows in DIR/results.parquet, written incrementally, resumable
    engine.py   cells on Dask distributed (embedded LocalCluster or an existing scheduler)
    tune.py     Optuna studies per controller, trials on the Dask workers, best set as ROS params
    report.py   heatmaps, box plots, worst cells' time series: PNGs and one self-contained HTML
"""
