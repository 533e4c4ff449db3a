"""The environment's configuration: one frozen dataclass that nests the reward's and the domain
randomisation's, and the one function that builds it from ``name=value`` pairs, checking every
name and every value's type before anything runs."""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass

from hero_sumo._cli import unknown_names
from hero_sumo.sim.sensors.lidar import CASTS
from hero_sumo.task.randomisation import Randomisation
from hero_sumo.task.rewards import RewardConfig

LEVELS = ("skill", "option")


@dataclass(frozen=True)
class EnvConfig:
    """Every knob of the environment. ``parallel_env(..., name=value)`` sets any of them, the reward's
    and the randomisation's too by their own names (``alpha=0.7``, ``camera_noise=8``)."""

    time_limit: float = 40.0  # s of simulated time, then the episode is truncated
    option_duration: float = 1.0  # s that keep lane / slow down / accelerate last
    lane_change_max: float = 10.0  # s after which an unfinished lane change fails
    initial_speed: float = 0.08  # m/s, the same for every learner (as in the paper)
    start_jitter: float = 0.15  # m: learners start uniformly this far around their departPos
    shuffle_starts: bool = False  # deal the learners the start slots in a seeded random order (varied roles)
    lateral_jitter: float = 0.0  # m: ... and this far off the lane centre
    yaw_jitter: float = 0.0  # rad: ... turned up to this much from the lane direction
    keep_lane_literal: bool = False  # the paper's keep lane: hold v and ω of the last step
    skill_options: tuple[int, ...] = (0, 1, 2, 3)  # skill level: options drawn for the agents
    skill_sensors: tuple[str, ...] = ("camera",)  # skill level: what the observation carries ("camera", "lidar")
    physics_hz: float = 60.0
    camera_size: int = 64
    camera_renderer: str = "raster"  # "raster": numpy/OpenCV, TinyRenderer's image at a fraction of its cost; "tiny": TinyRenderer
    lidar_rays: int = 360
    lidar_range: float = 1.5
    lidar_threads: int = 0
    lidar_cast: str = "bullet"  # "bullet": Bullet's rayTestBatch; "boxes": against the bodies' boxes in numpy; "hybrid": both (Lidar.scan_boxes)
    observe_others: bool = False  # option level: add the others' last options to s_h (a variant; not the paper's)
    observe_motion: bool = False  # option level: add the lidar of the agent's previous decision (motion; a variant)
    observe_role: bool = False  # option level: add the robot's role, one-hot (merger, partner), to s_h (a variant)
    sumo_backend: str = "auto"
    sumo_warnings: bool = False
    render_width: int = 960
    render_lidar: bool = True
    render_cameras: bool = True
    clip_commands: bool = True  # skill level: clip (v, ω) to the running option's bounds (False: pass through,
    #                             for a controller that runs its own options, e.g. hero_sumo.deploy)
    reward: RewardConfig = RewardConfig()  # r_h and r_l's weights (hero_sumo.task.rewards)
    randomisation: Randomisation = Randomisation()  # domain randomisation, all off (hero_sumo.task.randomisation)


_NESTED = {"reward": RewardConfig, "randomisation": Randomisation}


def _hints(cls) -> dict[str, typing.Any]:
    return typing.get_type_hints(cls)


def _typed(owner: str, name: str, value, hint):
    """``value`` as the field's type, or a ValueError naming the option and what it takes."""
    origin = typing.get_origin(hint)
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ValueError(f"{owner} option {name} takes true or false, got {value!r}")
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
            raise ValueError(f"{owner} option {name} takes a whole number, got {value!r}")
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{owner} option {name} takes a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{owner} option {name} takes a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        items = [value] if isinstance(value, str | int | float) and not isinstance(value, bool) else value
        if not isinstance(items, list | tuple):
            raise ValueError(f"{owner} option {name} takes a list, got {value!r}")
        inner = args[0] if args else str
        return tuple(_typed(owner, name, v, inner) for v in items)
    return value


def typed_options(owner: str, values: dict, cls) -> dict:
    """``values`` as the types of dataclass ``cls``'s fields (e.g. ``--sac`` options of SACConfig);
    an unknown name or a value of the wrong type raises a ValueError naming it and what is valid."""
    hints = _hints(cls)
    unknown = sorted(set(values) - set(hints))
    if unknown:
        raise ValueError(unknown_names(unknown, hints, f"{owner} option(s)"))
    return {name: _typed(owner, name, value, hints[name]) for name, value in values.items()}


def env_config(**kwargs) -> EnvConfig:
    """An :class:`EnvConfig` from flat ``name=value`` pairs (the reward's and the randomisation's
    names included, or ``reward=`` / ``randomisation=`` as a dict or dataclass). Unknown names and
    values of the wrong type raise before anything is built."""
    own = {f.name for f in dataclasses.fields(EnvConfig)} - set(_NESTED)
    nested_names = {k: {f.name for f in dataclasses.fields(c)} for k, c in _NESTED.items()}
    valid = own | set(_NESTED) | set().union(*nested_names.values())
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise TypeError(unknown_names(unknown, valid, "env option(s)"))
    hints = _hints(EnvConfig)
    top = {}
    nested: dict[str, dict] = {k: {} for k in _NESTED}
    for key, cls in _NESTED.items():
        given = kwargs.get(key)
        if isinstance(given, cls):
            nested[key] = dataclasses.asdict(given)
        elif isinstance(given, dict):
            bad = sorted(set(given) - nested_names[key])
            if bad:
                raise TypeError(unknown_names(bad, nested_names[key], f"{key} option(s)"))
            nested[key] = dict(given)
        elif given is not None:
            raise ValueError(f"env option {key} takes a dict of its options, got {given!r}")
    for name, value in kwargs.items():
        if name in _NESTED:
            continue
        for key, names in nested_names.items():
            if name in names:
                nested[key][name] = value
                break
        else:
            top[name] = _typed("env", name, value, hints[name])
    for key, cls in _NESTED.items():
        h = _hints(cls)
        top[key] = cls(**{n: _typed("env", n, v, h[n]) for n, v in nested[key].items()})  # validates its ranges
    bad = sorted(set(top.get("skill_sensors", ())) - {"camera", "lidar"})
    if bad:
        raise ValueError(f"skill_sensors may hold 'camera' and 'lidar', got {', '.join(map(repr, bad))}")
    choices = {"camera_renderer": ("raster", "tiny"), "sumo_backend": ("auto", "local", "process"), "lidar_cast": CASTS}
    for name, allowed in choices.items():
        if name in top and top[name] not in allowed:
            raise ValueError(f"env option {name} takes one of {', '.join(allowed)}, got {top[name]!r}")
    return EnvConfig(**top)


def parse_assignments(items: list[str], what: str) -> dict:
    """KEY=VALUE pairs from a command line; VALUE as JSON where it parses (numbers, true/false,
    lists), else a string."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--{what} expects KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out
