"""Ctrl-C and SIGTERM as Python exceptions, and where they must wait.

A Python signal handler runs wherever the interpreter next executes Python code.
Compiled Numba code calls back into Python now and then (to load a constant it
keeps pickled); a handler that raises there returns an error the compiled code
does not expect, and the process dies with a segmentation fault.  So the long
compiled calls (the solver's run of steps) run inside :func:`signals_held`: a
signal that arrives meanwhile is delivered, to the handler that was in place,
as soon as the call returns.  The same holds the signals while a run's outputs
are written, so that they are whole.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

#: the signals that end a run early
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, Slurm, ``docker stop``) raised as an interrupt, so a run ends as on Ctrl-C."""

    signal_name = "SIGTERM"


def signal_name(exc: BaseException) -> str:
    """"SIGTERM" for :class:`Terminated`, else "SIGINT"."""
    return getattr(exc, "signal_name", "SIGINT")


@contextmanager
def terminate_as_interrupt():
    """While inside, SIGTERM raises :class:`Terminated`; the previous handler is restored after.
    Only in the main thread (signal handlers live there); elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_held():
    """SIGINT and SIGTERM held back while inside, then delivered to the handlers that were in
    place (each once, in the order they came).  Main thread only; elsewhere nothing changes.
    A handler that is not Python's (ignored, default) is left alone."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = {}
    for s in STOP_SIGNALS:
        h = signal.getsignal(s)
        if callable(h):
            previous[s] = signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)
