"""What each stage-2 episode of a run plays: its exploration floor and which learners the rule
policy drives, a function of the episode's number alone, so the serial loop, any number of
workers and a resumed run agree.

The curriculum follows the paper (§III: the skills first, then "gradually increase the number of
vehicles to learn the coordination policy"): in its first stage only the merger learns, while the
rule policy drives its partners (the merger's opponent model still sees their options); then every
learner learns. ``merger-first:FRACTION:HANDOVER`` hands the partners over gradually: after the
first stage each partner is driven by the rule policy with a probability that falls linearly from
1 to 0 over HANDOVER of the run, drawn per partner and episode from the run's seed. ``none``:
everyone learns from the first episode.

A scripted partner's transitions are not stored, unless the run learns from them
(``TrainConfig.learn_from_scripted``, off-policy learners only): its own critic and actor then
learn the partner's role from the rule policy's experience before the partner is handed over.

The exploration floor ε: while exploring, an option is drawn uniformly with probability ε instead
of from the policy (``Learner.sample_options``), so no option's probability can reach zero while
the run trains; ε falls linearly from its start to its end value over a fraction of the run and
stays at the end value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hero_sumo.learn.base import linear_decay

CURRICULA = ("none", "merger-first")
_DRAWS = 0x5C  # keeps the partners' draws a stream of their own beside the episode's other seeds


@dataclass(frozen=True)
class EpisodePlan:
    floor: float = 0.0  # ε of the exploration floor
    scripted_share: float = 0.0  # the probability that the rule policy drives each learner but the merger
    draw_seed: int = 0  # the seed of the per-partner draws against scripted_share
    store_scripted: bool = False  # a scripted partner's transitions are stored (learn_from_scripted)

    def scripted(self, partners: list[str]) -> set[str]:
        """Which of ``partners`` (in the env's agent order) the rule policy drives this episode."""
        if self.scripted_share <= 0.0:
            return set()
        draws = np.random.default_rng(self.draw_seed).random(len(partners))
        return {a for a, u in zip(partners, draws, strict=True) if u < self.scripted_share}


def parse_curriculum(spec: str) -> tuple[str, float, float]:
    """``none``, or ``merger-first[:FRACTION[:HANDOVER]]`` (default 0.25 of the run's episodes with
    the partners scripted, then handed over at once): the name, the fraction and the handover's
    length as a fraction of the run; a ValueError names what is accepted."""
    name, *rest = str(spec).split(":")
    if name not in CURRICULA or len(rest) > 2:
        raise ValueError(f"curriculum must be one of {', '.join(CURRICULA)} (merger-first:FRACTION[:HANDOVER] for "
                         f"another length and a gradual handover), got {spec!r}")
    if name == "none":
        if rest:
            raise ValueError(f"curriculum 'none' takes no fraction, got {spec!r}")
        return name, 0.0, 0.0
    try:
        f = float(rest[0]) if rest else 0.25
        h = float(rest[1]) if len(rest) > 1 else 0.0
    except ValueError:
        raise ValueError(f"curriculum {spec!r}: FRACTION and HANDOVER after ':' must be numbers in [0, 1]") from None
    if not (0.0 <= f <= 1.0 and 0.0 <= h <= 1.0 and f + h <= 1.0):
        raise ValueError(f"curriculum {spec!r}: FRACTION and HANDOVER must be in [0, 1], their sum at most 1")
    return name, f, h


def check_floor(floor) -> tuple[float, float, float]:
    """``explore_floor`` as (start, end, fraction): each ε in [0, 1), the fraction in (0, 1]."""
    try:
        start, end, frac = (float(x) for x in floor)
    except (TypeError, ValueError):
        raise ValueError(f"explore_floor takes three numbers START,END,FRACTION (e.g. 0.2,0.05,0.5), got {floor!r}") from None
    if not (0.0 <= start < 1.0 and 0.0 <= end < 1.0 and 0.0 < frac <= 1.0):
        raise ValueError(f"explore_floor {floor!r}: START and END must be in [0, 1), FRACTION in (0, 1]")
    return start, end, frac


def scripted_share(cfg, episode: int) -> float:
    """The probability that a partner is scripted in stage-2 episode ``episode`` (1-based): 1 in the
    first stage, then falling linearly to 0 over the handover (at once without one)."""
    name, first, handover = parse_curriculum(cfg.curriculum)
    if name == "none":
        return 0.0
    if episode <= first * cfg.episodes:
        return 1.0
    if handover <= 0.0:
        return 0.0
    return max(0.0, 1.0 - (episode - first * cfg.episodes) / (handover * cfg.episodes))


def last_scripted_episode(cfg) -> int:
    """The last stage-2 episode in which the rule policy may drive a partner (0: none ever is):
    after it every learner learns in its role."""
    return max((e for e in range(1, cfg.episodes + 1) if scripted_share(cfg, e) > 0.0), default=0)


def episode_plan(cfg, episode: int) -> EpisodePlan:
    """The plan of stage-2 episode ``episode`` (1-based) of a run of ``cfg.episodes``."""
    start, end, frac = check_floor(cfg.explore_floor)
    floor = linear_decay(start, end, episode - 1, frac * cfg.episodes)
    return EpisodePlan(floor=floor, scripted_share=scripted_share(cfg, episode),
                       draw_seed=int(np.random.SeedSequence([cfg.seed, episode, _DRAWS]).generate_state(1)[0]),
                       store_scripted=cfg.learn_from_scripted)
