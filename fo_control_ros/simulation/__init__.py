"""ROS-free offline simulation: scenarios (scenario.py), the closed-loop runner with its one
documented step order (runner.py), metrics and the text table (metrics.py), thesis-layout figures
(plots.py), and the `fo-control sim` / `compare` commands (cli/simulation.py)."""
