"""The stage-2 methods by name, and what the rest of the package needs to know of each.

An entry (:class:`AlgoSpec`) names the learner class by its import path, so reading the registry
loads no learner (and no torch) until one is built. What a method *is* — on- or off-policy, a
centralised critic, a warm start, a decentralised policy to export, its tuning grid — is declared
on its :class:`hero_sumo.learn.base.Learner` subclass; the spec reads it from there, and an entry
may fix some of its config's values (HERO's variants are configurations of one learner).

Adding a method is one file (its Learner subclass) and one :func:`register` call. A method
defined outside the package is registered by a module of its own, named in the environment
variable ``HERO_SUMO_ALGOS`` (modules separated by commas), which the registry imports when it is
first read, in every process (rollout workers and the series' subprocesses included).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from dataclasses import dataclass, field

from hero_sumo._cli import did_you_mean

PLUGINS_ENV = "HERO_SUMO_ALGOS"


@dataclass(frozen=True)
class Tuning:
    """The equal tuning of a method: its learning-rate option(s), set together over the shared grid,
    then one knob (``key``) at ``default`` or ``alternative``: the one its reference tunes."""

    lr: tuple[str, ...]
    key: str
    default: float
    alternative: float


@dataclass(frozen=True)
class AlgoSpec:
    name: str
    learner: str  # "package.module:Class", a Learner subclass
    fixed: dict = field(default_factory=dict)  # config values the name fixes
    family: str | None = None  # the method whose tuned values it takes (default: itself)
    series: bool = True  # trained by a series unless the series names its methods
    summary: str = ""
    centralised: bool | None = None  # whether its critic reads every robot's state (None: the class says)

    def learner_class(self) -> type:
        module, _, name = self.learner.partition(":")
        return getattr(importlib.import_module(module), name)

    @property
    def config_class(self) -> type:
        return self.learner_class().config_class

    @property
    def tuning_family(self) -> str:
        return self.family or self.name

    @property
    def off_policy(self) -> bool:
        return bool(self.learner_class().off_policy)

    @property
    def centralised_critic(self) -> bool:
        return bool(self.learner_class().centralised_critic if self.centralised is None else self.centralised)

    @property
    def warm_start(self) -> bool:
        return bool(self.learner_class().warm_start)

    @property
    def exportable(self) -> bool:
        """A decentralised policy: each robot chooses from its own s_h (what the controller runs)."""
        return bool(self.learner_class().decentralised)

    @property
    def tuning(self) -> Tuning | None:
        return self.learner_class().tuning

    def config(self, overrides: dict):
        """The method's config dataclass: its fixed values, then ``overrides``."""
        return self.config_class(**{**self.fixed, **overrides})

    def config_fields(self) -> set[str]:
        return {f.name for f in dataclasses.fields(self.config_class)}


_ALGOS = "hero_sumo.learn.algos"
_BUILTIN = [
    AlgoSpec("hero", f"{_ALGOS}.hero:Hero", summary="HERO: soft actor-critic options with opponent models"),
    AlgoSpec("hero-noom", f"{_ALGOS}.hero:Hero", {"opponent_model": False}, "hero",
             summary="HERO without opponent models (the others' options unmodelled)"),
    AlgoSpec("hero-noom-actor", f"{_ALGOS}.hero:Hero", {"model_in_actor": False}, "hero",
             summary="HERO, the opponent model left out of the actor"),
    AlgoSpec("hero-noom-target", f"{_ALGOS}.hero:Hero", {"model_in_target": False}, "hero",
             summary="HERO, the opponent model left out of the critic's target"),
    AlgoSpec("idqn", f"{_ALGOS}.idqn:IDQN", summary="independent DQN per robot"),
    AlgoSpec("coma", f"{_ALGOS}.coma:COMA", summary="COMA: counterfactual multi-agent policy gradients"),
    AlgoSpec("maddpg", f"{_ALGOS}.maddpg:MADDPG", summary="MADDPG with Gumbel-softmax actors"),
    AlgoSpec("maac", f"{_ALGOS}.maac:MAAC", summary="MAAC: actor-attention-critic"),
    AlgoSpec("mappo", f"{_ALGOS}.mappo:MAPPO", summary="MAPPO: PPO with a centralised value"),
    AlgoSpec("hero-central", f"{_ALGOS}.hero:Hero", {"critic_obs": "all"}, "hero", series=False, centralised=True,
             summary="HERO whose critic reads every robot's s_h"),
    AlgoSpec("hero-shared", f"{_ALGOS}.hero:Hero", {"share": "robots"}, "hero", series=False,
             summary="HERO with one set of networks for all robots"),
    AlgoSpec("hero-roles", f"{_ALGOS}.hero:Hero", {"share": "roles"}, "hero", series=False,
             summary="HERO with one set of networks per role (needs --env observe_role=true)"),
    AlgoSpec("coma-shared", f"{_ALGOS}.coma:COMA", {"share_actor": True}, "coma", series=False,
             summary="COMA with one actor for all robots, told apart by a one-hot id (pymarl's)"),
    AlgoSpec("mappo-shared", f"{_ALGOS}.mappo:MAPPO", {"share_actor": True}, "mappo", series=False,
             summary="MAPPO with one actor for all robots, told apart by a one-hot id (MAPPO's default)"),
]

ALGOS: dict[str, AlgoSpec] = {s.name: s for s in _BUILTIN}
_plugins_loaded = False


def register(spec: AlgoSpec) -> AlgoSpec:
    """Add a method (or replace one of the same name)."""
    ALGOS[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    ALGOS.pop(name, None)


def load_plugins() -> None:
    """Import the modules named in ``HERO_SUMO_ALGOS`` (once per process): each registers its methods."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ImportError(f"{PLUGINS_ENV}={os.environ[PLUGINS_ENV]}: cannot import {module} ({exc})") from None


def algos() -> dict[str, AlgoSpec]:
    """Every registered method, the plugins' included."""
    load_plugins()
    return ALGOS


def spec(name: str) -> AlgoSpec:
    """The method called ``name``; an unknown name is a ValueError with the nearest one."""
    found = algos().get(name)
    if found is None:
        raise ValueError(f"unknown algo {name!r}{did_you_mean(name, ALGOS)}; valid: {', '.join(sorted(ALGOS))}")
    return found


def series_methods() -> list[str]:
    return [n for n, s in algos().items() if s.series]


def variants() -> list[str]:
    return [n for n, s in algos().items() if not s.series]
