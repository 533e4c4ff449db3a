"""Memory stays flat over many episodes (the full curve: benchmarks/memory.py): a leak of 0.5 MB an
episode fails, with SUMO in process and in a child process alike, and for a learner with its
rollout worker."""

import json
import subprocess
import sys

import pytest

from tests.support import ROOT

EPISODES, WARMUP = 40, 10
LIMIT_MB = 0.25 * (EPISODES - WARMUP)  # a quarter of a megabyte an episode: a 0.5 MB leak is twice over it


@pytest.mark.parametrize("child", [False, True], ids=["sumo-in-process", "sumo-in-a-child"])
def test_option_level_episodes_with_traffic_keep_the_resident_memory_flat(tiny_skills, child):
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "memory.py"), "--skills", str(tiny_skills),
                          "--episodes", str(EPISODES), "--warmup", str(WARMUP), "--every", "10", "--limit-mb", str(LIMIT_MB),
                          "--json", *(["--child-sumo"] if child else [])], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["child_sumo"] is child
    assert r["proxies_spawned"] > 40  # SUMO's cars entered and left, each with its Bullet proxy
    assert [ep for ep, _ in r["curve"]] == [1, 10, 20, 30, 40]
    assert r["growth_per_episode_mb"] < 0.25 and r["ok"], r["curve"]


def test_a_learner_and_its_rollout_worker_keep_the_resident_memory_flat(tiny_skills):
    """Stage 2 as train runs it: HERO's updates here, a worker process restoring its weights every
    episode; the curve sums both processes. The warm-up is 20 episodes: the learner's first updates
    (optimiser state, autograd buffers) add about 12 MB once, somewhere in episodes 10-20."""
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "memory.py"), "--skills", str(tiny_skills),
                          "--learner", "hero", "--workers", "1", "--episodes", str(EPISODES), "--warmup", "20",
                          "--every", "10", "--limit-mb", str(0.25 * (EPISODES - 20)), "--time-limit", "10", "--json"], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["learner"] == "hero" and r["workers"] == 1 and r["worker_restarts"] == 0
    assert [ep for ep, _ in r["curve"]] == [1, 10, 20, 30, 40]
    assert r["curve"][0][1] > 300  # both processes counted: torch, SUMO and Bullet in each
    assert r["growth_per_episode_mb"] < 0.25 and r["ok"], r["curve"]


def test_the_check_fails_a_leak_of_half_a_megabyte_an_episode(tiny_skills):
    """A leak put in on purpose (fresh pages, as a leak is once the free heap is used up: a C leak in
    SUMO or Bullet could first hide a few MB in it, which the 1,000-episode benchmark would not)."""
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "memory.py"), "--skills", str(tiny_skills),
                          "--episodes", "20", "--warmup", "5", "--every", "5", "--limit-mb", str(0.25 * 15),
                          "--time-limit", "4", "--leak-mb", "0.5", "--json"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["growth_per_episode_mb"] >= 0.4 and not r["ok"], r["curve"]
