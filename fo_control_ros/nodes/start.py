"""Start one node of the suite: `python -m fo_control_ros.nodes.start <node> [--ros-args ...]`.

A stop request (SIGINT / SIGTERM) may come while the interpreter is still importing rclpy and
numpy, seconds on a busy machine, before the node's own handlers are installed. The suite starts
its children with both signals blocked (the mask survives exec); here they are turned into a
clean exit 0, then unblocked, so a pending request is handled instead of killing the process.
`common.run_node` replaces these handlers once the node starts.
"""
import importlib
import signal
import sys

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _stop_early(signum, frame):
    raise SystemExit(0)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    for sig in STOP_SIGNALS:
        signal.signal(sig, _stop_early)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if not argv:
        print('usage: python -m fo_control_ros.nodes.start <node> [--ros-args ...]',
              file=sys.stderr)
        return 2
    node = argv[0]
    module = importlib.import_module(f'fo_control_ros.nodes.{node}')
    # rclpy reads its own arguments; argv[0] names the node module as a console script would
    return module.main([f'fo_control_ros.nodes.{node}'] + argv[1:])


if __name__ == '__main__':
    sys.exit(main())
