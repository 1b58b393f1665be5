"""The `fo-control` command: one entry point; the subcommands of each area live beside it in this
package (cli/NAME.py, each with register(subparsers)), on top of every layer."""
import argparse
import contextlib
import importlib
import os
import sys

# Before numpy loads: the models are small, and idle BLAS worker threads only spin against the
# control loops for the cores (node processes started by `up`/`demo`/`fly` inherit this).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

# Each module defines register(subparsers); a subcommand sets args.func(args) -> int exit code.
COMMAND_MODULES = [
    'fo_control_ros.cli.fractional',
    'fo_control_ros.cli.simulation',
    'fo_control_ros.cli.nodes',
    'fo_control_ros.cli.bag',
    'fo_control_ros.cli.mavlink',
    'fo_control_ros.cli.papers',
    'fo_control_ros.cli.robustness',
    'fo_control_ros.cli.campaign',
    'fo_control_ros.paramref',
]


@contextlib.contextmanager
def stop_signals_interrupt(defer=False):
    """SIGTERM and SIGINT raise KeyboardInterrupt while the block runs (a flight then hands the
    vehicle to the autopilot's hold and lands). SIGINT is set too: a process started with it
    ignored (a background job of a non-interactive shell) must still stop. With defer the handler
    only records the signal in the yielded list, for a loop that checks it at a safe point: an
    exception raised inside rclpy's C++ (a message being converted) comes out as a pybind11
    RuntimeError and can leave the executor unable to take a service's answer. The previous
    handlers are restored after."""
    import signal
    requested = []

    def interrupt(signum, _frame):
        requested.append(signum)
        if not defer:
            raise KeyboardInterrupt
    old = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield requested
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='fo-control',
        description='Adaptive (DSAC / FO-DSAC / ASC) quadrotor attitude control: simulate, fly, '
                    'record, analyse.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, 'func', None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (ValueError, FileNotFoundError) as exc:
        print(f'fo-control {args.command}: error: {exc}', file=sys.stderr)
        return 1

