"""One piece of work in a forked process beside this one: a run's figures while the run's own
process writes result.nc and the report, so the two use both cores.

Fork (not spawn): the child starts at once with the result in memory, nothing is pickled on the
way in, and only the return value (a list of paths) comes back through a pipe. It is safe here
because nothing in the child uses a threading layer the parent started (the simulation runs no
numba parallel regions) and the child only draws and writes files.

Ctrl-C and errors: the child ignores SIGINT (a terminal sends it to the whole process group; the
parent handles it) and turns any exception into a message, never a traceback of its own.
:meth:`Beside.stop` (called on the way out in every case) sends a child that still runs one
SIGTERM, which it raises as KeyboardInterrupt, and waits for it: its atomic writes remove their
temporaries before the caller looks at what was written. Where fork does not exist the work runs in this process when
:meth:`Beside.join` is called.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable

__all__ = ["Beside"]

#: seconds a child is given to stop after Ctrl-C before it is killed
STOP_WAIT = 30.0


class Beside:
    """``Beside(fn, *args)`` starts ``fn(*args)`` in a forked child; :meth:`join` returns its value
    or raises its exception (Ctrl-C in the child as KeyboardInterrupt)."""

    def __init__(self, fn: Callable, *args) -> None:
        self._fn, self._args = fn, args
        self._proc = None
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        ctx = multiprocessing.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(send, fn, args), daemon=True)
        self._proc.start()
        send.close()

    def join(self):
        if self._proc is None:
            return self._fn(*self._args)
        try:
            kind, value = self._recv.recv()
        except EOFError:  # the child died without a word (killed outright)
            self._proc.join()
            raise RuntimeError(f"the figure process ended with exit code {self._proc.exitcode}") from None
        self._proc.join()
        if kind == "ok":
            return value
        if kind == "interrupted":
            raise KeyboardInterrupt
        raise value

    def stop(self) -> None:
        """Stop a child that still runs (SIGTERM, then SIGKILL after :data:`STOP_WAIT` s) and reap it."""
        p = self._proc
        if p is None or p.exitcode is not None:
            return
        if p.is_alive():
            os.kill(p.pid, signal.SIGTERM)
            p.join(STOP_WAIT)
            if p.is_alive():
                p.kill()
        p.join()


def _stop_requested(signum, frame):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the cleanup that follows is not cut short
    raise KeyboardInterrupt


def _child(send, fn, args) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_requested)
    try:
        try:
            message = ("ok", fn(*args))
        except KeyboardInterrupt:
            message = ("interrupted", None)
        except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
            message = ("error", exc)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the answer is not cut short either
        try:
            send.send(message)
        except Exception:  # an exception that does not pickle: its text
            send.send(("error", RuntimeError(f"{type(message[1]).__name__}: {message[1]}")))
    except KeyboardInterrupt:  # a stop request in the instant before the answer: the parent sees EOF
        pass
    finally:
        send.close()
