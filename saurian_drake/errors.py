"""Errors a user can cause and fix; the CLI prints them as one line."""


class SaurianError(Exception):
    """Base of every error that is the input's fault, not the program's."""


class ScenarioError(SaurianError):
    """A scenario file (or a field of it) is wrong."""


class InfeasibleGaitError(SaurianError):
    """A gait request cannot meet its constraints; the message lists which."""


class FieldError(ScenarioError):
    """One field of a config is wrong: `field` names it within its config.

    A config dataclass's `__post_init__` raises it with the field's own name;
    the scenario's loader, which knows where that config sits in the file,
    reports it as "field 'a.b[2].c': why".
    """

    def __init__(self, field: str, why: str):
        super().__init__(f"field '{field}': {why}")
        self.field = field
        self.why = why
