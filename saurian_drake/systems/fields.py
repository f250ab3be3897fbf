"""Rules on the fields of the scenario's config dataclasses.

A config dataclass states its rules where its fields are declared:

- a rule on one value sits in the field's metadata, written with the
  helpers below (`positive(1e-3)` instead of `1e-3`), so that the scenario's
  check reads it on the raw YAML before loading and names the field's path
  (`systems.scenario.check_schema`);
- a rule between fields sits in the dataclass's `__post_init__`, which raises
  `errors.FieldError(field, why)`; yaml_load_typed sets the fields of an
  instance made with the defaults, so the scenario's loader calls every
  loaded config's `__post_init__` once more and prefixes the field's path.

Drake's own configs (MultibodyPlantConfig, SimulatorConfig) cannot carry
our metadata: the scenario states their rules in a table by type
(`scenario.FOREIGN_RULES`), in the same form.
"""

from __future__ import annotations

import dataclasses
import typing

from saurian_drake.errors import FieldError

POSITIVE, NON_NEGATIVE, NEGATIVE = "positive", "non-negative", "negative"


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a field's raw value must be (every part optional)."""

    # A number's sign, or every entry's of a list: POSITIVE, NON_NEGATIVE or NEGATIVE.
    sign: str | None = None
    # A text's allowed values.
    choices: tuple = ()
    # A list's allowed lengths.
    lengths: tuple = ()
    # A list of mappings whose entries' field of this name increases strictly.
    increasing: str | None = None
    # A text's own check: returns why the value is wrong, or None.
    check: typing.Callable[[str], str | None] | None = None


def rule_of(field: dataclasses.Field) -> Rule | None:
    """The Rule a dataclass field carries, or None."""
    return field.metadata.get("rule")


def _field(default, factory, rule: Rule) -> dataclasses.Field:
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={"rule": rule})
    return dataclasses.field(default=default, metadata={"rule": rule})


def positive(default=None, *, factory=None):
    """A field whose value (or each entry) must be > 0."""
    return _field(default, factory, Rule(sign=POSITIVE))


def non_negative(default=None, *, factory=None):
    """A field whose value (or each entry) must be >= 0."""
    return _field(default, factory, Rule(sign=NON_NEGATIVE))


def listed(factory, *, sign=None, lengths=(), increasing=None):
    """A list field: its allowed lengths, its entries' sign, an order."""
    return _field(None, factory, Rule(sign=sign, lengths=lengths, increasing=increasing))


def checked(default, check):
    """A text field with a check of its own (`check(value)` says why it is wrong, or None)."""
    return _field(default, None, Rule(check=check))


def sign_problem(sign: str | None, value) -> str | None:
    """Why a number breaks a sign rule, or None."""
    if sign == POSITIVE and value <= 0:
        return f"must be positive, got {value!r}"
    if sign == NON_NEGATIVE and value < 0:
        return f"must not be negative, got {value!r}"
    if sign == NEGATIVE and value >= 0:
        return f"must be negative (a stable root), got {value!r}"
    return None


def require(config, sign: str, *names: str) -> None:
    """Raises FieldError for the first of `names` whose value breaks `sign`
    (for a `__post_init__` of a dataclass whose fields carry no metadata)."""
    for name in names:
        why = sign_problem(sign, getattr(config, name))
        if why is not None:
            raise FieldError(name, why)
