"""The benchmark as a file: a smoke benchmark trains what is missing, resumes to nothing, writes
the results page; a bad file is one line naming the file and the fix; runs of another protocol
are refused."""

import csv
import json
import subprocess
import sys

import pytest


def _rows(run_dir):
    """metrics.csv's stage-2 rows without the wall-clock column."""
    with open(run_dir / "metrics.csv", newline="") as fh:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(fh) if r["stage"] == "option"]


def _bench(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "hero_sumo", "benchmark", *map(str, args)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)


@pytest.fixture
def bench_here(tmp_path, monkeypatch, capsys):
    """``hero-sumo benchmark ARGS`` in this process, from tmp_path (for the calls that train nothing):
    (exit status, stdout, stderr)."""
    from hero_sumo.benchmark import main

    monkeypatch.chdir(tmp_path)

    def run(*args):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.mark.parametrize("text, says", [
    ('[benchmark]\nmethod = ["hero"]\n[tasks.merge]\n', "unknown key(s) benchmark.method (did you mean benchmark.methods?)"),
    ('[benchmark]\nseeds = "5"\n[tasks.merge]\n', "benchmark.seeds must be a whole number"),
    ('[tasks.merge]\nmethods = ["hero", "madpg"]\n', "unknown method(s) madpg (did you mean maddpg?)"),
    ('[tasks.merge]\nepsiodes = 3\n', "unknown key(s) tasks.merge.epsiodes (did you mean tasks.merge.episodes?)"),
    ('[tasks.nowhere]\n', "tasks.nowhere:"),
    ('[benchmark]\nseeds = 2\n', "no task: add a table [tasks.NAME]"),
    ('[benchmark]\npreset = "smok"\n[tasks.merge]\n', "unknown preset smok (did you mean smoke?)"),
    ('[tasks.merge\n', "not a valid TOML file"),
])
def test_a_bad_benchmark_file_is_one_line_naming_it_and_nothing_is_written(tmp_path, bench_here, text, says):
    f = tmp_path / "bench.toml"
    f.write_text(text)
    code, _, err = bench_here(f, "--status")
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"error: {f}: ") and says in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml"]


@pytest.mark.slow
def test_a_smoke_benchmark_trains_what_is_missing_writes_the_page_and_refuses_another_protocol(tmp_path, bench_here):
    f = tmp_path / "bench.toml"
    f.write_text('[benchmark]\nmethods = ["hero"]\nseeds = 1\neval_episodes = 2\npreset = "smoke"\n'
                 '[tasks.merge]\nepisodes = 2\n')
    code, _, err = bench_here(f, "--tasks", "mrge")
    assert code == 2 and "unknown task(s) of this benchmark mrge (did you mean merge?)" in err
    first = _bench(tmp_path, f)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    run = tmp_path / "merge" / "hero-s0"
    cfg = json.loads((run / "config.json").read_text())
    assert (cfg["algo"], cfg["seed"], cfg["episodes"], cfg["preset"]) == ("hero", 0, 2, "smoke")
    assert cfg["skills_file"].endswith("skills/set-0/skills.pt")  # stage 1 with the run's own seed, shared by the methods
    assert json.loads((tmp_path / "merge" / "skills" / "set-0" / "config.json").read_text())["seed"] == 0
    assert (run / "checkpoints" / "policy.pt").is_file() and (tmp_path / "merge" / "skills" / "rule-0.json").is_file()
    page = (tmp_path / "README.md").read_text()
    assert "`hero-sumo benchmark bench.toml --report`" in page and "1 of 1 runs complete" in page
    assert "## `merge` (merge-v1)" in page and "| hero | 1 |" in page and "| rule | 1 skill sets |" in page
    summary = json.loads((tmp_path / "merge" / "summary.json").read_text())
    assert summary["algos"]["hero"]["seeds"] == [0] and "last" in summary["algos"]["hero"]
    alone = subprocess.run([sys.executable, "-m", "hero_sumo.train", "merge", "--preset", "smoke", "--episodes", "2",
                            "--eval-episodes", "2", "--run-dir", str(tmp_path / "alone"), "--no-progress"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=600)
    assert alone.returncode == 0, alone.stderr[-2000:]
    assert _rows(tmp_path / "alone") == _rows(run)  # train with no option is the benchmark's run: every row the same
    code, out, _ = bench_here(f)
    assert code == 0 and "start:" not in out  # nothing left to train
    code, out, _ = bench_here(f, "--status")
    assert code == 0 and "1/1" in out and "complete" in out
    (run / "config.json").write_text(json.dumps({**cfg, "curriculum": "none"}))  # as an older protocol trained it
    code, _, err = bench_here(f)
    assert code == 2 and "merge/hero-s0 (curriculum)" in err and "Move them out" in err
