"""Ctrl-C that reaches a place which cannot raise it.

Python delivers SIGINT as a :class:`KeyboardInterrupt` in whatever Python frame runs next. When that
frame is a ctypes callback (llvmlite calls one for every object numba compiles into its cache),
ctypes cannot pass the exception on: it hands it to ``sys.unraisablehook``, which prints
"Exception ignored on calling ctypes callback function", and the command carries on as if nothing
was pressed. While :func:`watching` is active, such a swallowed interrupt is not printed but
remembered, and :func:`checkpoint` raises it again where the command can handle it.

The other way round: a Ctrl-C that lands inside a library object's ``__init__`` (llvmlite's
``ObjectRef`` while numba loads its cache) leaves a half-built object, whose ``__del__`` fails
later ("Exception ignored in … AttributeError: … '_as_parameter_'"), printed on stderr beside the
command's one line. Once a Ctrl-C has been received in :func:`watching`, unraisable exceptions are
no longer printed, for the rest of the process: it is stopping, and says so in one line.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

__all__ = ["checkpoint", "received", "watching"]

_pending = False
_interrupted = False  # a Ctrl-C reached this process while watching


def _remember_interrupts(previous):
    def hook(unraisable) -> None:
        global _pending
        if isinstance(unraisable.exc_type, type) and issubclass(unraisable.exc_type, KeyboardInterrupt):
            _pending = True  # checkpoint() raises it again
            return
        if _interrupted:  # a finalizer of what the interrupt cut short: not the command's to report
            return
        previous(unraisable)

    return hook


def _quiet(unraisable) -> None:
    """``sys.unraisablehook`` after a Ctrl-C (see the module's docstring)."""


def _note_interrupt(signum, frame):
    """Python's own SIGINT handler (raise KeyboardInterrupt), remembering that it ran."""
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def received() -> bool:
    """True once a Ctrl-C reached this process while :func:`watching`: an exception raised after it
    may be the interrupt wrapped by a library that did not chain it (pydantic reports a
    KeyboardInterrupt raised while it builds a validator as a ``SchemaError`` whose text only
    names it), so the command treats it as the interrupt."""
    return _interrupted


def checkpoint() -> None:
    """Raise the :class:`KeyboardInterrupt` that was swallowed on its way, if one was."""
    global _pending
    if _pending:
        _pending = False
        raise KeyboardInterrupt


@contextlib.contextmanager
def watching():
    """Remember swallowed interrupts for the duration (``sys.unraisablehook`` wrapped; every other
    unraisable exception still goes to the previous hook); the hook is restored after."""
    global _pending, _interrupted
    _pending = False
    _interrupted = False
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _remember_interrupts(previous_hook)
    noting = threading.current_thread() is threading.main_thread() and (
        signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if noting:
        signal.signal(signal.SIGINT, _note_interrupt)
    try:
        yield
    finally:
        if noting and signal.getsignal(signal.SIGINT) is _note_interrupt:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = _quiet if _interrupted else previous_hook
        _pending = False
