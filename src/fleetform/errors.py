"""Exceptions shared by the whole package."""


class ParameterError(ValueError):
    """Bad input: the message names the field (dotted path), the agent and the value."""


class OutputLockedError(RuntimeError):
    """Another fleetform process is writing into the same output folder (it holds the folder's
    lock, :func:`fleetform._atomic.locked_folder`); exit code 1 on the command line."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) during a command; the message says what was written before it stopped."""
