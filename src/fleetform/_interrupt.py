"""Ctrl-C that reaches a place which cannot raise it.

Python delivers SIGINT as a :class:`KeyboardInterrupt` in whatever Python frame runs next. When that
frame is a ctypes callback (llvmlite calls one for every object numba compiles into its cache),
ctypes cannot pass the exception on: it hands it to ``sys.unraisablehook``, which prints
"Exception ignored on calling ctypes callback function", and the command carries on as if nothing
was pressed. While :func:`watching` is active, such a swallowed interrupt is not printed but
remembered, and :func:`checkpoint` raises it again where the command can handle it.
"""

from __future__ import annotations

import contextlib
import sys

__all__ = ["checkpoint", "watching"]

_pending = False


def _remember_interrupts(previous):
    def hook(unraisable) -> None:
        global _pending
        if isinstance(unraisable.exc_type, type) and issubclass(unraisable.exc_type, KeyboardInterrupt):
            _pending = True  # checkpoint() raises it again
            return
        previous(unraisable)

    return hook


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
    global _pending
    _pending = False
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _remember_interrupts(previous_hook)
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        _pending = False
