"""The robustness table: every controller variant x actuator model x maneuver x perturbation.

cells.py flies one cell (spec dict -> record dict) with the engine's parts (campaign.variants,
simulation.perturbations, result.reduce_run), table.py drives the passes (nominal, single,
combined) on a campaign.executor and writes JSON / CSV / heatmap / the Markdown table, goals.py
asks the pass/fail questions, cli/robustness.py is `fo-control robustness`. docs/robustness.md
describes the cells and the metrics.
"""
