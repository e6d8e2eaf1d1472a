"""Ctrl-C that reaches a place which cannot raise it.

Python delivers SIGINT as a :class:`KeyboardInterrupt` in whatever Python frame runs next. When that
frame is a ctypes callback (llvmlite calls one for every object numba compiles into its cache),
ctypes cannot pass the exception on: it prints "Exception ignored on calling ctypes callback" and
the command carries on as if nothing was pressed. While :func:`watching` is active, SIGINT also
sets a flag; :func:`checkpoint` raises the interrupt again where the command can handle it, and the
swallowed copy is not printed.
"""

from __future__ import annotations

import contextlib
import signal
import sys

__all__ = ["checkpoint", "pending", "watching"]

_pending = False


def _on_sigint(signum, frame):
    global _pending
    _pending = True
    raise KeyboardInterrupt


def _quiet_interrupts(previous):
    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_type, type) and issubclass(unraisable.exc_type, KeyboardInterrupt):
            return  # the flag is set: checkpoint() raises it again
        previous(unraisable)

    return hook


def pending() -> bool:
    """True when a SIGINT arrived since :func:`watching` began and no handler has taken it."""
    return _pending


def checkpoint() -> None:
    """Raise :class:`KeyboardInterrupt` if a SIGINT arrived that was swallowed on its way."""
    if _pending:
        raise KeyboardInterrupt


@contextlib.contextmanager
def watching():
    """Watch for SIGINT for the duration: the handler raises KeyboardInterrupt as Python's default
    does and also remembers it. Only the default handler is replaced (an embedding application's
    own handler is left alone); both the handler and ``sys.unraisablehook`` are restored after."""
    global _pending
    _pending = False
    mine = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if mine:
        signal.signal(signal.SIGINT, _on_sigint)
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_interrupts(previous_hook)
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        if mine and signal.getsignal(signal.SIGINT) is _on_sigint:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        _pending = False
