"""Speed of the shipped controllers on a 20 s full-actuator cell (thesis references, Iris, 1 kHz).

    python benchmarks/shipped_speed.py [--seconds 20] [--repeat 2]

For each shipped file (config/asc.yaml, dsac.yaml, fodsac.yaml, pid.yaml) and for a plant-only
loop (zero torque, the same runner, plant, actuator model and reference model), the process CPU
time of simulation.runner.run (best of --repeat), the real-time factor (simulated s / CPU s) and
the cost relative to the plant-only loop of the same run (a ratio, so the figure holds on a loaded
machine). Target: 20x real time for every shipped controller.
"""
import argparse
import os
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))   # run from a checkout

from fo_control_ros.control import make_controller  # noqa: E402
from fo_control_ros.control.base import COMMON_PARAMS, Controller  # noqa: E402
from fo_control_ros.simulation.perturbations import thesis_setpoint  # noqa: E402
from fo_control_ros.simulation.runner import run  # noqa: E402
from fo_control_ros.simulation.scenario import scenario_from_dict  # noqa: E402

SHIPPED = ('asc', 'dsac', 'fodsac', 'pid')
TARGET = 20.0


class _Zero(Controller):
    """Zero torque: the runner, plant and reference model alone."""
    NAME = 'zero'
    PARAMS = COMMON_PARAMS

    def _step(self, t, y, yr, xm, um):
        return [0.0, 0.0, 0.0], []


def cpu_of(sc, make, repeat):
    best = float('inf')
    for _ in range(repeat):
        ctrl = make()
        c0 = time.process_time()
        run(sc, ctrl)
        best = min(best, time.process_time() - c0)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    ap.add_argument('--repeat', type=int, default=2)
    a = ap.parse_args(argv)
    sc = scenario_from_dict({'name': 'thesis_full', 'duration': a.seconds,
                             'setpoint': thesis_setpoint(1.0), 'plant': {'actuator': 'full'}})
    plant = cpu_of(sc, _Zero, a.repeat)
    print(f'{"loop":8s} {"CPU s":>8s} {"x real time":>12s} {"/ plant-only":>13s}')
    print(f'{"plant":8s} {plant:8.2f} {a.seconds / plant:12.1f} {1.0:13.2f}')
    for name in SHIPPED:
        cpu = cpu_of(sc, lambda: make_controller(name), a.repeat)
        rt = a.seconds / cpu
        print(f'{name:8s} {cpu:8.2f} {rt:12.1f} {cpu / plant:13.2f}'
              f'   {"ok" if rt >= TARGET else "below"} the {TARGET:g}x target')


if __name__ == '__main__':
    main()
