"""The robustness table: every controller variant x actuator model x maneuver x perturbation.

The table is a campaign of the one experiment engine (sim/campaigns/robustness.yaml, run by
campaign.engine.run_campaign with its combined stage); table.py narrows it, turns its rows into
the table's records and writes JSON / CSV / heatmap / the Markdown table, cells.py flies one cell
as a one-cell campaign, goals.py asks the pass/fail questions, cli/robustness.py is `fo-control
robustness`. docs/robustness.md describes the cells and the metrics.
"""
