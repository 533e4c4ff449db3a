"""rliable's statistics as the comparison uses them (Agarwal et al. 2021): the interquartile mean and
the mean with stratified-bootstrap 95% intervals (a rate's within [0, 1]), the probability of
improvement, every draw seeded."""

from __future__ import annotations

import contextlib
import warnings

import numpy as np

METRICS = ["success_rate", "collision_rate", "off_road_rate", "mean_speed", "mean_episode_reward"]
RATES = {"success_rate", "collision_rate", "off_road_rate"}
LEARNED = 0.8  # a run "learns" when its greedy success rate reaches this
REPS = 2000  # bootstrap resamples


@contextlib.contextmanager
def seeded(seed: int):
    """A reproducible bootstrap: rliable's StratifiedBootstrap draws its resamples from numpy's global
    generator (not from the RandomState it passes to arch), so seed that one for the call and
    restore it after. Also silences arch's FutureWarning about that RandomState."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield np.random.RandomState(seed)
    finally:
        np.random.set_state(state)


def iqm_of(x: np.ndarray) -> float:
    """The interquartile mean: the mean of the middle half of the values, as ``scipy.stats.trim_mean(x,
    0.25)`` computes it (the same partition and mean, so the same bits) without its per-call
    overhead, which dominated the bootstrap's 2,000 resamples per figure."""
    a = np.ravel(np.asarray(x, float))
    cut = int(0.25 * a.size)
    return float(np.mean(np.partition(a, (cut, a.size - cut - 1))[cut:a.size - cut]))


def _improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(a run of X scores higher than a run of Y) + half the ties: rliable's
    ``probability_of_improvement`` for one task (its Mann-Whitney U over the pairs), counted directly."""
    x, y = np.ravel(x), np.ravel(y)
    if np.array_equal(x, y):
        return 0.5
    wins = (x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum()
    return float(np.mean([wins / (x.size * y.size)]))


def interval_stats(values, seed: int = 0) -> dict:
    """IQM and mean of per-run scores, each with a 95% stratified-bootstrap (percentile) interval."""
    from rliable import library as rly

    v = np.asarray(values, float).reshape(-1, 1)
    with seeded(seed) as rs:
        point, ci = rly.get_interval_estimates({"x": v}, lambda s: np.array([iqm_of(s), float(np.mean(s))]), reps=REPS,
                                               random_state=rs)
    (iqm, mean), ((iqm_lo, mean_lo), (iqm_hi, mean_hi)) = point["x"], ci["x"]
    return {"mean": float(mean), "ci95": [float(mean_lo), float(mean_hi)], "iqm": float(iqm),
            "iqm_ci95": [float(iqm_lo), float(iqm_hi)]}


def prob_improvement(x, y, seed: int = 0) -> dict:
    """P(a run of X scores higher than a run of Y) + half the ties, with its bootstrap interval."""
    from rliable import library as rly

    pairs = {"x,y": (np.asarray(x, float).reshape(-1, 1), np.asarray(y, float).reshape(-1, 1))}
    with seeded(seed) as rs:
        point, ci = rly.get_interval_estimates(pairs, _improvement, reps=REPS, random_state=rs)
    lo, hi = np.ravel(ci["x,y"])
    return {"p": float(np.ravel(point["x,y"])[0]), "ci95": [float(lo), float(hi)]}
