"""The robustness table: every controller variant x actuator model x maneuver x perturbation.

cells.py holds the pure cell evaluation (spec dict -> record dict) and the scenario builder,
table.py the table driver (process pool, JSON / CSV / heatmap), commands.py `fo-control
robustness`. docs/robustness.md describes the cells, the metrics and the fair-tuning protocol.
"""
