"""A series through Ray: the same run and summary as local processes, failures retried once and
then reported (a local Ray of 2 CPUs)."""

import json
import shutil
import subprocess
import sys

import pytest

from tests.support import ROOT

pytest.importorskip("ray")
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]  # smoke series: `make test-fast` leaves them out


def _strip(d, drop=("stage2_s", "runs")):
    if isinstance(d, dict):
        return {k: _strip(v, drop) for k, v in d.items() if k not in drop}
    if isinstance(d, list):
        return [_strip(x, drop) for x in d]
    return d


def test_a_smoke_series_on_a_local_ray_gives_the_summary_of_local_processes(tmp_path, smoke_series):
    """The shared smoke series again on Ray, from the same sets of skills (a copy: nothing shared is written)."""
    from tests.commands.conftest import SERIES_ARGS

    shutil.copytree(smoke_series / "skills", tmp_path / "skills")
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *SERIES_ARGS, "--skills-dir", str(tmp_path / "skills"),
                          "--out", str(tmp_path / "ray"), "--ray", "local"], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "start: hero_sumo.train merge --seed" not in res.stdout  # the skills were there: only the runs trained
    ray, local = (json.loads((d / "summary.json").read_text()) for d in (tmp_path / "ray", smoke_series))
    assert _strip(ray) == _strip(local)  # only where the runs are and how long they took differ
    assert [p.split("/")[-1] for p in ray["algos"]["hero"]["runs"]] == ["hero-s0", "hero-s1"]
    assert ray["algos"]["hero"]["success_rate"]["per_seed"] == local["algos"]["hero"]["success_rate"]["per_seed"]
    for seed in (0, 1):
        assert (tmp_path / "ray" / f"hero-s{seed}" / "checkpoints" / "policy.pt").is_file()


def test_a_command_that_fails_on_ray_is_run_once_more_and_then_reported(tmp_path, capsys):
    from hero_sumo.experiments import series

    logs = [tmp_path / f"{k}.log" for k in range(2)]
    with series.on_ray("local"):
        series._run_commands([(["hero_sumo.no_such_module"], logs[0]), (["hero_sumo.train", "--help"], logs[1])], parallel=2)
    printed = capsys.readouterr().out
    assert printed.count("retry: hero_sumo.no_such_module") == 1 and "retry: hero_sumo.train" not in printed
    assert "1 command(s) failed on Ray: hero_sumo.no_such_module (exit 1 twice" in printed
    assert logs[0].read_text().count("No module named hero_sumo.no_such_module") == 2
    assert "usage: hero-sumo train" in logs[1].read_text()
    assert series._ON_RAY["address"] is None  # the block restores the local runner
