"""Exceptions shared by the whole package."""


class ParameterError(ValueError):
    """Bad input: the message names the field (dotted path), the agent and the value."""


class ControllerFault(RuntimeError):
    """A fault of the controller (or of a run) at a given time for a given agent.

    Attributes: ``agent`` (name, or None), ``time`` (s), ``code`` (a ``FAULT_*`` code of
    :mod:`fleetform.vehicles.layout`)."""

    def __init__(self, message: str, agent: str | None = None, time: float = float("nan"), code: int = 0):
        super().__init__(message)
        self.agent = agent
        self.time = time
        self.code = code


class NonFiniteFault(ControllerFault):
    """A NaN or Inf in the state or in the computed inputs (FAULT_NAN)."""


class ThrustFault(ControllerFault):
    """The commanded thrust f fell to or below f_min (FAULT_THRUST)."""


class AttitudeSingularityFault(ControllerFault):
    """The desired thrust direction reached f_d3 = −1, where R_d of (4.26) is singular (FAULT_FD3)."""


class DivergenceFault(ControllerFault):
    """The position error exceeded the divergence limit e_max (FAULT_DIVERGED)."""


class ReferenceFault(ControllerFault):
    """The reference is infeasible: f_r ≤ 0 or r3 near −1 (FAULT_REFERENCE)."""


class TrackLostFault(ControllerFault):
    """An agent's localization track was lost for longer than allowed (FAULT_TRACK_LOST)."""


class OutputLockedError(RuntimeError):
    """Another fleetform process is writing into the same output folder (it holds the folder's
    lock, :func:`fleetform._atomic.locked_folder`); exit code 1 on the command line."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) during a command; the message says what was written before it stopped."""
