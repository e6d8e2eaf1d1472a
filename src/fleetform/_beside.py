"""One piece of work in a forked process beside this one: a run's figures while the run's own
process writes result.nc and the report, so the two use both cores.

The process is forked before the work exists (``Beside("module:function")``), at the start of a
run, and spends the simulation's time on that function, imported in the child only
(:func:`fleetform.viz.warm.warm_up`: matplotlib imported, fonts loaded, the mathtext parser built).
``start(fn, *args)`` then sends the work through a pipe (pickled: a SimResult of one agent recorded
at 1 kHz is about 75 kB per simulated second), and only the return value (a list of paths) comes
back. Forking at the start, before the run has started any thread, keeps the child free of other
threads' locks.

A parent killed outright (SIGKILL) leaves no child behind: the child holds only its own ends of the
pipes, so it sees the end of the work pipe and ends (or, busy with figures, ends when they are
written). Ctrl-C and errors: the child ignores SIGINT (a terminal sends it to the whole process group; the
parent handles it) and turns any exception into a message, never a traceback of its own.
:meth:`Beside.stop` (called on the way out in every case) sends a child that still runs one
SIGTERM, which it raises as KeyboardInterrupt, and waits for it: its atomic writes remove their
temporaries before the caller looks at what was written. Where fork does not exist the work runs
in this process when :meth:`Beside.join` is called.
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing
import os
import pickle
import signal
import threading
from collections.abc import Callable

__all__ = ["Beside"]

#: seconds a child is given to stop after Ctrl-C before it is killed
STOP_WAIT = 30.0


class Beside:
    """``b = Beside("module:function")`` forks a child that imports and runs that function (the
    warm-up, imported in the child only) and waits; ``b.start(fn, *args)`` hands it ``fn(*args)``; ``b.join()`` returns its value or raises its exception (Ctrl-C in the
    child as KeyboardInterrupt); ``b.stop()`` ends the child whatever state it is in."""

    def __init__(self, warm: str | None = None) -> None:
        self._work = None
        self._proc = None
        self._sender = None
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        ctx = multiprocessing.get_context("fork")
        self._recv, answer = ctx.Pipe(duplex=False)
        ask, self._send = ctx.Pipe(duplex=False)
        # the child closes its copies of the parent's ends: else, with the parent killed outright
        # (SIGKILL), its own copy of the work pipe's write end kept it waiting for work for ever
        parents = (self._recv, self._send)
        self._proc = ctx.Process(target=_child, args=(ask, answer, warm, parents), daemon=True)
        self._proc.start()
        answer.close()
        ask.close()

    def start(self, fn: Callable, *args) -> None:
        """Hand over the work; returns at once (a thread writes it into the pipe, which blocks
        until the child, perhaps still warming up, reads it)."""
        if self._proc is None:
            self._work = (fn, args)
            return
        payload = pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)  # errors raised here

        def send():
            with contextlib.suppress(OSError):  # the child was stopped
                self._send.send_bytes(payload)
                self._send.close()

        self._sender = threading.Thread(target=send, name="fleetform-figures-send", daemon=True)
        self._sender.start()

    def join(self):
        if self._proc is None:
            fn, args = self._work
            return fn(*args)
        try:
            kind, value = self._recv.recv()
            self._sender.join()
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
        if self._sender is None:
            with contextlib.suppress(OSError):
                self._send.close()  # a child still waiting for work sees EOF and ends
        if p.is_alive():
            os.kill(p.pid, signal.SIGTERM)
            p.join(STOP_WAIT)
            if p.is_alive():
                p.kill()
        p.join()
        if self._sender is not None:
            self._sender.join(STOP_WAIT)  # the pipe broke with the child: it ends at once


def _stop_requested(signum, frame):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the cleanup that follows is not cut short
    raise KeyboardInterrupt


def _child(ask, answer, warm, parents) -> None:
    """The child's whole life; it ends with ``os._exit``, not through multiprocessing's exit path,
    which flushes sys.stdout and sys.stderr: a lock that another thread of the parent held at the
    fork (a thread writing to stderr, say) is held for ever in the child, and that flush waited on
    it until :meth:`Beside.stop` killed the child (tests/reliability/test_beside.py). The child
    writes nothing to either stream; its answer has gone through the pipe by then.

    ``parents``: the parent's ends of the two pipes, closed here first, so that the parent's death
    is an end of file on the work pipe (the child then ends) and a broken answer pipe."""
    try:
        for end in parents:
            end.close()
        _serve(ask, answer, warm)
    finally:
        os._exit(0)


def _serve(ask, answer, warm) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_requested)
    try:
        try:
            if warm is not None:
                try:
                    module, _, name = warm.partition(":")
                    getattr(importlib.import_module(module), name)()
                except Exception:  # noqa: BLE001 - only a head start; the work itself reports errors
                    pass
            try:
                fn, args = pickle.loads(ask.recv_bytes())
            except EOFError:  # no work: the run ended before it had any
                return
            message = ("ok", fn(*args))
        except KeyboardInterrupt:
            message = ("interrupted", None)
        except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
            message = ("error", exc)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the answer is not cut short either
        try:
            answer.send(message)
        except Exception:  # an exception that does not pickle: its text
            answer.send(("error", RuntimeError(f"{type(message[1]).__name__}: {message[1]}")))
    except KeyboardInterrupt:  # a stop request in the instant before the answer: the parent sees EOF
        pass
    finally:
        answer.close()
