"""What each stage-2 episode of a run plays: its exploration floor and which learners the rule
policy drives, a function of the episode's number alone, so the serial loop, any number of
workers and a resumed run agree.

The curriculum follows the paper (§III: the skills first, then "gradually increase the number of
vehicles to learn the coordination policy"): in its first stage only the merger learns, while the
rule policy drives its partners (the merger's opponent model still sees their options); then every
learner learns. ``none`` is the protocol of the results before 0.3: everyone learns from the first
episode.

The exploration floor ε: while exploring, an option is drawn uniformly with probability ε instead
of from the policy (``Learner.sample_options``), so no option's probability can reach zero while
the run trains; ε falls linearly from its start to its end value over a fraction of the run and
stays at the end value.
"""

from __future__ import annotations

from dataclasses import dataclass

from hero_sumo.learn.base import linear_decay

CURRICULA = ("none", "merger-first")


@dataclass(frozen=True)
class EpisodePlan:
    floor: float = 0.0  # ε of the exploration floor
    scripted_partners: bool = False  # the rule policy drives every learner but the merger (not stored)


def parse_curriculum(spec: str) -> tuple[str, float]:
    """``none``, or ``merger-first[:FRACTION]`` (default 0.25 of the run's episodes with the partners
    scripted): the name and the fraction; a ValueError names what is accepted."""
    name, _, frac = str(spec).partition(":")
    if name not in CURRICULA:
        raise ValueError(f"curriculum must be one of {', '.join(CURRICULA)} (merger-first:FRACTION for another length), got {spec!r}")
    if name == "none":
        if frac:
            raise ValueError(f"curriculum 'none' takes no fraction, got {spec!r}")
        return name, 0.0
    try:
        f = float(frac) if frac else 0.25
    except ValueError:
        raise ValueError(f"curriculum {spec!r}: the fraction after ':' must be a number in [0, 1]") from None
    if not 0.0 <= f <= 1.0:
        raise ValueError(f"curriculum {spec!r}: the fraction after ':' must be in [0, 1]")
    return name, f


def check_floor(floor) -> tuple[float, float, float]:
    """``explore_floor`` as (start, end, fraction): each ε in [0, 1), the fraction in (0, 1]."""
    try:
        start, end, frac = (float(x) for x in floor)
    except (TypeError, ValueError):
        raise ValueError(f"explore_floor takes three numbers START,END,FRACTION (e.g. 0.2,0.05,0.5), got {floor!r}") from None
    if not (0.0 <= start < 1.0 and 0.0 <= end < 1.0 and 0.0 < frac <= 1.0):
        raise ValueError(f"explore_floor {floor!r}: START and END must be in [0, 1), FRACTION in (0, 1]")
    return start, end, frac


def episode_plan(cfg, episode: int) -> EpisodePlan:
    """The plan of stage-2 episode ``episode`` (1-based) of a run of ``cfg.episodes``."""
    start, end, frac = check_floor(cfg.explore_floor)
    floor = linear_decay(start, end, episode - 1, frac * cfg.episodes)
    name, first = parse_curriculum(cfg.curriculum)
    return EpisodePlan(floor=floor, scripted_partners=name == "merger-first" and episode <= first * cfg.episodes)
