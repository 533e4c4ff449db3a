"""A joint action checked whole before the env changes any state: unknown agents, missing ones,
options that are not whole numbers in range, commands that are not two finite numbers are each an
:class:`InvalidAction` naming the agent and what it takes; the env is unchanged and usable."""

from __future__ import annotations

import math
from numbers import Integral
from typing import Any

import numpy as np

from hero_sumo.task.options import N_OPTIONS


class InvalidAction(ValueError):
    """A joint action the env cannot take; nothing of it was applied."""


def _unknown(actions: dict, possible: list[str]) -> None:
    if not isinstance(actions, dict):
        raise InvalidAction(f"actions are a dict {{agent: action}}, got {type(actions).__name__}")
    unknown = [a for a in actions if a not in possible]
    if unknown:
        raise InvalidAction(f"no agent(s) {', '.join(map(repr, unknown))} in this env; its agents: {', '.join(possible)}")


def as_option(agent: str, value: Any) -> int:
    """An option index from an int, a numpy integer or a one-element integer array."""
    v = value
    if isinstance(v, np.ndarray) and v.size == 1 and np.issubdtype(v.dtype, np.integer):
        v = v.reshape(()).item()
    if isinstance(v, bool) or not isinstance(v, Integral):
        raise InvalidAction(f"agent {agent!r}: an option is a whole number 0-{N_OPTIONS - 1}, got {value!r}")
    if not 0 <= int(v) < N_OPTIONS:
        raise InvalidAction(f"agent {agent!r}: option {int(v)} is out of range 0-{N_OPTIONS - 1}")
    return int(v)


def check_options(actions: dict, deciding: list[str], possible: list[str]) -> dict[str, int]:
    """The options of the deciding agents (the others' entries are ignored, as PettingZoo allows)."""
    _unknown(actions, possible)
    missing = [a for a in deciding if a not in actions]
    if missing:
        raise InvalidAction(f"agent(s) {', '.join(map(repr, missing))} must choose an option this step "
                            "(infos[agent]['needs_decision'] is True)")
    return {a: as_option(a, actions[a]) for a in deciding}


def check_commands(actions: dict, live: list[str], possible: list[str]) -> dict[str, tuple[float, float]]:
    """(v, ω) of every live agent: two finite numbers each."""
    _unknown(actions, possible)
    missing = [a for a in live if a not in actions]
    if missing:
        raise InvalidAction(f"agent(s) {', '.join(map(repr, missing))} need a command (v, ω) this step")
    out = {}
    for a in live:
        try:
            v, omega = (float(x) for x in np.asarray(actions[a], dtype=float).reshape(2))
        except (TypeError, ValueError):
            raise InvalidAction(f"agent {a!r}: a command is two numbers (v m/s, ω rad/s), got {actions[a]!r}") from None
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise InvalidAction(f"agent {a!r}: a command must be finite, got ({v}, {omega})")
        out[a] = (v, omega)
    return out
