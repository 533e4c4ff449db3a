"""Memory stays flat over many episodes in one process (the full curve: benchmarks/memory.py)."""

import json
import subprocess
import sys

from tests.support import ROOT


def test_option_level_episodes_with_traffic_keep_the_resident_memory_flat(tiny_skills):
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "memory.py"), "--skills", str(tiny_skills),
                          "--episodes", "40", "--warmup", "10",
                          "--every", "10", "--limit-mb", "20", "--json"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["proxies_spawned"] > 40  # SUMO's cars entered and left, each with its Bullet proxy
    assert [ep for ep, _ in r["curve"]] == [1, 10, 20, 30, 40]
    assert r["growth_after_warmup_mb"] < 20 and r["ok"]
