"""Exceptions shared by the whole package."""


class ParameterError(ValueError):
    """Bad input: the message names the field (dotted path), the agent and the value."""
