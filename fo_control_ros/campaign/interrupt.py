"""Ctrl-C in a campaign or a tuning study: the first one stops it cleanly, a second one at once.

A KeyboardInterrupt raised at an arbitrary point can land inside a Parquet write or an Optuna
storage call (half-asked trials, rows written twice). So the first SIGINT only sets a flag that the
loops check between steps: they cancel what is queued, write what finished, close the trials in
flight as interrupted, and then raise KeyboardInterrupt (exit code 130). A second SIGINT raises
at once, as usual.
"""
import signal
import threading
from contextlib import contextmanager


@contextmanager
def graceful_sigint(log=print):
    """Yield a threading.Event that is set by the first SIGINT (main thread only; elsewhere the
    event is never set and SIGINT keeps its handler)."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.getsignal(signal.SIGINT)

    def first(signum, frame):
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        log('interrupted: finishing the writes (Ctrl-C again to stop at once)')

    signal.signal(signal.SIGINT, first)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)
