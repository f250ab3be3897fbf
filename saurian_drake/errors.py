"""Errors a user can cause and fix; the CLI prints them as one line."""


class SaurianError(Exception):
    """Base of every error that is the input's fault, not the program's."""


class ScenarioError(SaurianError):
    """A scenario file (or a field of it) is wrong."""


class InfeasibleGaitError(SaurianError):
    """A gait request cannot meet its constraints; the message lists which."""
