"""A run directory works wherever it is copied and whatever the working directory: its config.json
names its scenario and skills relative to itself (older runs: relative to where training ran, or
absolute), and evaluate finds them, or says exactly what to pass."""

import json
import shutil
import subprocess
import sys

import pytest

from tests.support import ROOT

COMMITTED = ROOT / "results" / "merge" / "hero-s0"  # a committed run of the benchmark: its policy.pt alone
SKILLS_SET = ROOT / "results" / "merge" / "skills" / "set-0"


def _evaluate(cwd, *args):
    return subprocess.run([sys.executable, "-m", "hero_sumo.evaluate", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture
def cloned_series(tmp_path):
    """The committed run and its set of skills under another root, as a clone at another path has
    them, with config.json naming the skills by the training machine's absolute path."""
    clone = tmp_path / "elsewhere" / "results" / "merge"
    run = clone / "hero-s0"
    shutil.copytree(COMMITTED, run)
    shutil.copytree(SKILLS_SET, clone / "skills" / "set-0")
    cfg = json.loads((run / "config.json").read_text())
    cfg["skills_file"] = "/nowhere/main/results/merge/skills/set-0/skills.pt"
    cfg["scenario"] = "scenarios/merge.sumocfg"  # relative to the working directory of training
    (run / "config.json").write_text(json.dumps(cfg, indent=2))
    return run


def test_a_cloned_run_evaluates_from_any_folder_and_on_a_scenario_named(cloned_series, tmp_path):
    other = tmp_path / "somewhere_else"
    other.mkdir()
    res = _evaluate(other, cloned_series, "--episodes", "1")
    assert res.returncode == 0, res.stderr
    ev = json.loads((cloned_series / "eval_1ep.json").read_text())  # the committed 100-episode eval.json is kept
    assert ev["episodes"] == 1 and ev["checkpoint"] == "policy.pt"
    assert not ev["scenario"].startswith("/")  # recorded relative to the run directory
    res = _evaluate(other, cloned_series, "--episodes", "1", "--scenario", "merge_traffic")
    assert res.returncode == 0, res.stderr
    assert json.loads((cloned_series / "eval_merge_traffic.json").read_text())["episodes"] == 1


def test_a_run_copied_without_its_skills_names_the_fix_and_takes_them_by_hand(tmp_path):
    run = tmp_path / "alone"
    shutil.copytree(COMMITTED, run)
    res = _evaluate(tmp_path, run, "--episodes", "1")
    cfg = json.loads((run / "config.json").read_text())
    if (ROOT / cfg["skills_file"]).is_file() and cfg["skills_file"].startswith("/"):
        pytest.skip("the config names the skills by an absolute path that exists on this machine")
    assert res.returncode == 2 and "--skills" in res.stderr and res.stderr.count("\n") == 1
    res = _evaluate(tmp_path, run, "--episodes", "1", "--skills", SKILLS_SET / "skills.pt")
    assert res.returncode == 0, res.stderr


def test_a_new_run_directory_names_its_paths_relative_to_itself(smoke_run):
    cfg = json.loads((smoke_run / "config.json").read_text())
    assert cfg["scenario"] == "merge"  # trained on the shipped scenarios/merge.sumocfg: named, found anywhere
    assert cfg["skills_file"] is None  # the run trained its own skills (skills.pt beside config.json)


def test_no_committed_file_carries_an_absolute_path_of_the_machine_that_wrote_it():
    import re

    pattern = re.compile(r'"(/(?:work|root|home|tmp)/[^"]*)"')
    found = []
    for f in (ROOT / "results").rglob("*"):
        if f.suffix in (".json", ".csv", ".md") and f.is_file():
            found += [f"{f.relative_to(ROOT)}: {m}" for m in pattern.findall(f.read_text(errors="replace"))]
    assert found == []


def test_a_run_keeps_its_evaluated_policy_small_and_it_evaluates_alone(smoke_run, tmp_path):
    """checkpoints/policy.pt: the best checkpoint's greedy policy alone (what a committed series keeps
    of every run): evaluated with nothing else, it gives the run's own evaluation."""
    policy = smoke_run / "checkpoints" / "policy.pt"
    assert policy.is_file() and policy.stat().st_size < 0.5 * (smoke_run / "checkpoints" / "best.pt").stat().st_size
    run = tmp_path / "policy_only"
    shutil.copytree(smoke_run, run)
    for f in ("best.pt", "last.pt", "resume.pt"):
        (run / "checkpoints" / f).unlink(missing_ok=True)
    res = _evaluate(tmp_path, run, "--episodes", "3")
    assert res.returncode == 0, res.stderr
    alone, full = (json.loads((d / "eval.json").read_text()) for d in (run, smoke_run))
    assert alone["checkpoint"] == "policy.pt"
    for key in ("success_rate", "collision_rate", "off_road_rate", "mean_speed", "mean_episode_reward"):
        assert alone[key] == full[key], key


def test_every_committed_run_keeps_the_weights_its_evaluation_read_and_nothing_more():
    runs = sorted(p.parent for p in (ROOT / "results").rglob("eval.json"))
    assert runs, "the benchmark has no committed run"
    assert [d for d in runs if not (d / "checkpoints" / "policy.pt").is_file()] == []
    heavy = [p for p in (ROOT / "results").rglob("*.pt") if p.name not in ("policy.pt", "skills.pt")]
    assert heavy == []  # no best.pt, last.pt or replay beside the policy: a clone stays small


def test_every_committed_run_is_the_benchmarks_under_the_protocol_train_gives_today(monkeypatch):
    """results/ holds the benchmark alone: each run directory is a (task, method, seed) of
    results/benchmark.toml, trained with what train gives by default."""
    from hero_sumo.experiments import benchmark

    monkeypatch.chdir(ROOT)
    bench = benchmark.load("results/benchmark.toml")
    tasks = bench.select()
    assert benchmark.off_protocol(bench, tasks) == []
    expected = {d.resolve() for t in tasks for _, _, d in t.runs(bench.out)}
    committed = {p.parent.resolve() for p in (ROOT / "results").rglob("config.json") if p.parent.parent.name != "skills"}
    assert committed <= expected, sorted(str(d) for d in committed - expected)


def test_a_run_directory_copied_alone_evaluates_and_exports_anywhere(smoke_run, tmp_path):
    """A run holds what it needs: its policy and its skills (copied in when given with --skills), each
    with its SHA-256; moved with nothing else to a folder of its own, it evaluates and exports."""
    run = tmp_path / "far" / "away" / "run"
    shutil.copytree(smoke_run, run)
    for f in ("best.pt", "last.pt", "resume.pt"):
        for g in (f, f + ".sha256"):
            (run / "checkpoints" / g).unlink(missing_ok=True)
    shutil.rmtree(run / "checkpoints" / "candidates", ignore_errors=True)
    assert sorted(p.name for p in run.rglob("*.pt")) == ["policy.pt", "skills.pt"]
    assert all((p.parent / (p.name + ".sha256")).is_file() for p in run.rglob("*.pt"))
    other = tmp_path / "cwd"
    other.mkdir()
    res = _evaluate(other, run, "--episodes", "2")
    assert res.returncode == 0, res.stderr
    assert json.loads((run / "eval_2ep.json").read_text())["checkpoint"] == "policy.pt"
    res = subprocess.run([sys.executable, "-m", "hero_sumo.export", str(run), "--out", str(tmp_path / "robot")], cwd=other,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    spec = json.loads((tmp_path / "robot" / "controller.json").read_text())
    assert spec["checkpoint"] == "policy.pt" and (tmp_path / "robot" / spec["skills"]).is_file()


def test_a_run_given_skills_keeps_its_own_copy_with_the_digest(tiny_skills, tmp_path):
    from hero_sumo import rundir
    from hero_sumo.learn.run.config import make_config
    from hero_sumo.learn.run.trainer import train

    cfg = make_config("merge", "smoke", skills_file=str(tiny_skills), workers=0, episodes=2, eval_episodes=1,
                      select_top=0)
    train(cfg, tmp_path / "run", progress=False)
    own = tmp_path / "run" / "skills.pt"
    assert own.read_bytes() == tiny_skills.read_bytes()
    assert rundir.verified_bytes(own) == own.read_bytes() and rundir.digest_path(own).is_file()
