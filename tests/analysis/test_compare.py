"""The comparison's statistics and files, on run directories written here (no training)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.support import ROOT


def test_iqm_and_mean_with_bootstrap_intervals_that_stay_within_the_rates_range():
    from hero_sumo.analysis.stats import interval_stats

    scores = [1.0, 1.0, 0.9, 0.95, 0.0, 1.0, 1.0, 0.8, 0.99, 1.0]
    s = interval_stats(scores)
    assert s["mean"] == pytest.approx(np.mean(scores))
    assert s["iqm"] == pytest.approx(np.mean(sorted(scores)[2:8]))  # 25% trimmed at each end (2 of 10)
    for point, (lo, hi) in ((s["mean"], s["ci95"]), (s["iqm"], s["iqm_ci95"])):
        assert 0.0 <= lo <= point <= hi <= 1.0
    assert s["ci95"][0] < 0.8  # the one failed run widens the mean's interval ...
    assert s["iqm_ci95"][0] > s["ci95"][0]  # ... more than the IQM's
    assert interval_stats(scores) == s  # the bootstrap is seeded
    assert interval_stats([0.0] * 10) == {"mean": 0.0, "ci95": [0.0, 0.0], "iqm": 0.0, "iqm_ci95": [0.0, 0.0]}


def test_probability_of_improvement():
    from hero_sumo.analysis.stats import prob_improvement

    assert prob_improvement([1.0] * 5, [0.0] * 5)["p"] == 1.0
    assert prob_improvement([0.5] * 5, [0.5] * 5)["p"] == 0.5  # ties count half
    p = prob_improvement([1.0, 0.9, 0.8, 0.2], [0.85, 0.3, 0.1, 0.0])
    assert p["p"] == pytest.approx((4 + 4 + 3 + 2) / 16)  # of the 16 pairs, x wins 4 + 4 + 3 + 2
    assert 0.0 <= p["ci95"][0] <= p["p"] <= p["ci95"][1] <= 1.0


def _fake_run(root, algo, seed, success, last_success, skills_file="skills.pt"):
    d = root / f"{algo}-s{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"algo": algo, "seed": seed, "skills_file": str(skills_file)}))
    for name, s in (("eval.json", success), ("eval_last.json", last_success)):
        (d / name).write_text(json.dumps({"algo": algo, "episodes": 100, "success_rate": s, "collision_rate": 1.0 - s,
                                          "off_road_rate": 0.0, "mean_speed": 0.1, "mean_episode_reward": 20 * s,
                                          "checkpoint_episode": 300, "timings": {"stage2_s": 100.0}}))
    (d / "metrics.csv").write_text("stage,episode,success\n" + "".join(f"option,{e},{e % 2 == 0}\n" for e in range(1, 41)))
    return d


def _rule_file(out, k, success):
    """OUT/skills/rule-K.json, as ensure_skills writes it."""
    (out / "skills" / f"rule-{k}.json").write_text(json.dumps({"algo": "rule", "episodes": 100, "success_rate": success,
                                                              "collision_rate": 0.1, "off_road_rate": 0.0,
                                                              "mean_speed": 0.1, "mean_episode_reward": 15.0}))


def test_compare_writes_the_summary_a_reviewer_asks_for(tmp_path):
    runs = [_fake_run(tmp_path / "runs", "hero", s, v, v) for s, v in enumerate([1.0, 0.95, 0.9, 1.0, 0.3])]
    runs += [_fake_run(tmp_path / "runs", "idqn", s, v, v / 2) for s, v in enumerate([0.9, 0.5, 0.0, 0.85, 0.6])]
    out = tmp_path / "cmp"
    (out / "skills").mkdir(parents=True)
    for k, v in enumerate([0.9, 0.8]):
        _rule_file(out, k, v)
    tuning = tmp_path / "elsewhere" / "tuning.json"  # another comparison's tuning, as --train --tuning uses it
    tuning.parent.mkdir()
    tuning.write_text(json.dumps({"chosen": {"idqn": {"lr": 3e-3}}}))
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *map(str, runs), "--out", str(out), "--tuning", str(tuning)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tuning"] == {"file": str(tuning), "chosen": {"idqn": {"lr": 3e-3}},
                                 "runs_use_chosen": {"hero": True, "idqn": False}}  # the fake runs hold no learner values
    hero, idqn, rule = (summary["algos"][a] for a in ("hero", "idqn", "rule"))
    assert hero["seeds"] == [0, 1, 2, 3, 4] and hero["success_rate"]["per_seed"] == [1.0, 0.95, 0.9, 1.0, 0.3]
    assert hero["protocol"] == ["curriculum none, no floor, warm start 0"]  # config.json of before 0.3 names none
    for entry in (hero, idqn, rule, hero["last"], idqn["last"]):
        for m in ("success_rate", "collision_rate", "off_road_rate"):
            x = entry[m]
            assert {"mean", "ci95", "iqm", "iqm_ci95", "per_seed"} <= set(x)
            assert 0.0 <= x["ci95"][0] <= x["mean"] <= x["ci95"][1] <= 1.0
    assert hero["learned_fraction"] == 0.8 and idqn["learned_fraction"] == 0.4 and idqn["last"]["learned_fraction"] == 0.0
    assert idqn["last"]["success_rate"]["mean"] == pytest.approx(np.mean([0.45, 0.25, 0.0, 0.425, 0.3]))
    assert rule["seeds"] == [0, 1] and rule["seeds_are"] == "skill sets"
    # of the 25 pairs (ties half): 1.0 and 1.0 beat all 5, 0.95 all 5, 0.9 four and ties one, 0.3 one
    assert summary["prob_improvement"]["hero>idqn"]["p"] == pytest.approx((5 + 5 + 5 + 4.5 + 1) / 25)
    assert set(summary["prob_improvement"]) == {"hero>idqn", "hero>rule"}
    import cv2

    for name in ("comparison.png", "profiles.png", "curves.png"):  # real pictures, not empty files
        img = cv2.imread(str(out / name))
        assert img is not None and img.shape[0] > 200 and img.shape[1] > 400 and img.std() > 10, name
    table = (out / "table.md").read_text()
    assert "| hero | 5 | 0.95 [" in table  # the IQM of 5 runs: the mean of the middle 3 (0.95, 1.0, 0.9)
    assert "| rule | 2 skill sets |" in table and "| idqn | 5 |" in table
    # a second compare over the same runs writes the same summary (every bootstrap seeded)
    import shutil

    shutil.copytree(out / "skills", tmp_path / "again" / "skills")
    again = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *map(str, runs), "--out", str(tmp_path / "again"),
                            "--tuning", str(tuning)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    second = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert second["algos"]["hero"] == hero and second["prob_improvement"] == summary["prob_improvement"]


def test_compare_rewrites_only_the_readme_block_and_refuses_a_readme_without_markers(tmp_path):
    from hero_sumo.analysis.report import README_BEGIN, README_END

    runs = [_fake_run(tmp_path / "runs", "hero", s, v, v) for s, v in enumerate([1.0, 0.9])]
    readme = tmp_path / "README.md"
    readme.write_text(f"# r\nbefore\n{README_BEGIN}\n| stale |\n{README_END}\nafter\n")
    cmd = [sys.executable, "-m", "hero_sumo.compare", *map(str, runs), "--out", str(tmp_path / "cmp"), "--readme", str(readme)]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    text = readme.read_text()
    assert "| stale |" not in text and "| hero | 2 |" in text and text.startswith("# r\nbefore\n") and text.endswith("after\n")
    readme.write_text("no markers\n")
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "add them" in res.stderr
    assert readme.read_text() == "no markers\n"  # untouched
    bad = subprocess.run([sys.executable, "-m", "hero_sumo.compare", str(tmp_path)], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "error:" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "hero_sumo.compare", "--algos", "dqn", str(runs[0])], cwd=ROOT,
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown method" in bad.stderr


def test_tuning_scores_the_second_half_of_the_validations_and_a_failed_run_loses(tmp_path):
    from hero_sumo.experiments.tuning import tuning_score

    d = tmp_path / "run"
    d.mkdir()
    assert tuning_score(d) == -float("inf")
    (d / "eval.json").write_text(json.dumps({"episodes": 0}))
    (d / "validation.csv").write_text("stage,episode,val_success\nwarm_start,0,0.9\noption,50,0.0\noption,100,0.2\n"
                                      "option,150,0.6\noption,200,1.0\n")
    assert tuning_score(d) == pytest.approx(0.8)


def test_compare_reports_the_runs_on_a_scenario_they_were_not_trained_on(tmp_path):
    runs = [_fake_run(tmp_path / "runs", "hero", s, v, v) for s, v in enumerate([1.0, 0.9, 0.8])]
    for d, v in zip(runs, [0.5, 0.0, 1.0], strict=True):
        ev = json.loads((d / "eval.json").read_text())
        (d / "eval_bend_heldout.json").write_text(json.dumps({**ev, "success_rate": v, "collision_rate": 1 - v}))
    out = tmp_path / "cmp"
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *map(str, runs), "--out", str(out),
                          "--eval-on", "bend_heldout"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    held = json.loads((out / "summary.json").read_text())["transfer"]["bend_heldout"]["hero"]
    assert held["seeds"] == [0, 1, 2] and held["success_rate"]["per_seed"] == [0.5, 0.0, 1.0]
    assert held["learned_fraction"] == pytest.approx(1 / 3)
    assert "On `bend_heldout` (not trained on):" in (out / "table.md").read_text()


def test_a_series_refuses_complete_runs_trained_on_another_set_of_skills_before_training_anything(tmp_path):
    out = tmp_path / "cmp"
    for seed in (0, 1):  # both trained on set 0, as a one-set series trains them
        _fake_run(out, "hero", seed, 1.0, 1.0, skills_file=out / "skills/set-0/skills.pt")
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", "--train", "scenarios/merge.sumocfg", "--seeds", "2",
                          "--skill-sets", "3", "--algos", "hero", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    msg = res.stderr.strip().splitlines()
    assert len(msg) == 1 and "hero-s1 (trained on set-0, the series gives seed 1 set-1)" in msg[0] and "hero-s0" not in msg[0]
    assert not (out / "skills").exists()  # nothing was trained


def test_the_rule_row_holds_the_sets_of_skills_the_runs_were_trained_on(tmp_path):
    out = tmp_path / "cmp"
    runs = [_fake_run(tmp_path / "runs", "hero", seed, v, v, skills_file=out / "skills/set-0/skills.pt")
            for seed, v in enumerate([1.0, 0.5])]
    (out / "skills").mkdir(parents=True)
    for k, v in enumerate([0.9, 0.2, 0.3]):  # sets 1 and 2 trained for a later series, no run on them
        _rule_file(out, k, v)
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *map(str, runs), "--out", str(out)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    rule = json.loads((out / "summary.json").read_text())["algos"]["rule"]
    assert rule["seeds"] == [0] and rule["success_rate"]["per_seed"] == [0.9]


def test_tuning_runs_the_grid_on_the_comparisons_skills_and_keeps_a_knob_only_when_it_scores_higher(tmp_path, monkeypatch):
    from hero_sumo.experiments import series, tuning

    out = tmp_path / "cmp"
    (out / "skills/set-0").mkdir(parents=True)
    for name in ("skills.pt", "skills_eval.json"):  # set 0 trained: tuning trains no skills
        (out / "skills/set-0" / name).write_text("{}")
    score = {"idqn": lambda v: {3e-3: 0.5}.get(v["lr"], 0.1) + (0.2 if v.get("eps_decay_fraction") == 0.25 else 0.0),
             "mappo": lambda v: {3e-4: 0.4}.get(v["lr"], 0.0) - (0.3 if v.get("entropy_coef") == 0.05 else 0.0)}
    launched = []

    def fake_run_jobs(jobs, parallel, done=series._complete):
        for args, run_dir in jobs:
            if done(run_dir):  # the set of skills
                continue
            skills = args[args.index("--skills") + 1]
            assert Path(skills).exists(), skills
            values = dict(args[i + 1].split("=") for i, a in enumerate(args) if a == "--learner")
            values = {k: float(v) for k, v in values.items()}
            launched.append((args[args.index("--algo") + 1], values, args[args.index("--seed") + 1]))
            run_dir.mkdir(parents=True)
            (run_dir / "eval.json").write_text(json.dumps({"episodes": 0}))
            s = score[args[args.index("--algo") + 1]](values)
            (run_dir / "validation.csv").write_text(f"stage,episode,val_success\noption,50,{s}\noption,100,{s}\n")

    monkeypatch.setattr(series, "_run_jobs", fake_run_jobs)
    rec = tuning.tune("scenarios/merge.sumocfg", out, ["idqn", "mappo"], 1, None)
    assert [(a, v) for a, v, _ in launched] == [
        ("idqn", {"lr": 3e-4}), ("idqn", {"lr": 1e-3}), ("idqn", {"lr": 3e-3}),
        ("mappo", {"lr": 3e-4}), ("mappo", {"lr": 1e-3}), ("mappo", {"lr": 3e-3}),
        ("idqn", {"lr": 3e-3, "eps_decay_fraction": 0.25}), ("mappo", {"lr": 3e-4, "entropy_coef": 0.05})]
    assert {seed for *_, seed in launched} == {str(tuning.TUNING_SEED0)}  # never a reporting seed
    assert rec["skills"] == str(out / "skills/set-0/skills.pt")
    assert rec["chosen"] == {"idqn": {"lr": 3e-3, "eps_decay_fraction": 0.25}, "mappo": {"lr": 3e-4, "entropy_coef": 0.01}}
    assert json.loads((out / "tuning.json").read_text())["chosen"] == rec["chosen"]
    assert series.chosen_values(out / "tuning.json", "idqn") == rec["chosen"]["idqn"]
    rows = (out / "tuning.md").read_text().splitlines()
    assert rows[0].startswith("| method | lr 0.0003 | lr 0.001 | lr 0.003 |") and len(rows) == 4
    assert rows[2] == "| idqn | 0.10 | 0.10 | 0.50 | eps_decay_fraction=0.25 (default 0.5): 0.70 | lr=0.003, eps_decay_fraction=0.25 |"


def test_a_series_refuses_complete_runs_trained_with_other_values_than_the_tuning_chose(tmp_path):
    out = tmp_path / "cmp"
    d = _fake_run(out, "idqn", 0, 1.0, 1.0, skills_file=out / "skills/set-0/skills.pt")
    cfg = json.loads((d / "config.json").read_text())
    (d / "config.json").write_text(json.dumps({**cfg, "learner_resolved": {"lr": 1e-3, "eps_decay_fraction": 0.5}}))
    (out / "tuning.json").write_text(json.dumps({"chosen": {"idqn": {"lr": 3e-3, "eps_decay_fraction": 0.5}}}))
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", "--train", "scenarios/merge.sumocfg", "--seeds", "1",
                          "--algos", "idqn", "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    msg = res.stderr.strip().splitlines()
    assert len(msg) == 1 and "idqn-s0 (trained with lr=0.001 not 0.003 of" in msg[0] and "eps_decay_fraction" not in msg[0]
    assert not (out / "skills").exists()


def test_across_puts_several_comparisons_in_one_table_and_the_readme(tmp_path):
    from hero_sumo.analysis.report import across_markers
    from hero_sumo.analysis.summary import write

    ACROSS_BEGIN, ACROSS_END = across_markers()  # the default block, "scenarios"

    for name, hero, idqn in (("road_a", [1.0, 0.9, 0.2], [0.0, 0.1, 0.0]), ("road_b", [0.85, 0.0, 0.0], None)):
        runs = [_fake_run(tmp_path / name / "runs", "hero", s, v, v) for s, v in enumerate(hero)]
        runs += [_fake_run(tmp_path / name / "runs", "idqn", s, v, v) for s, v in enumerate(idqn or [])]
        (tmp_path / name / "skills").mkdir()
        _rule_file(tmp_path / name, 0, 0.75)
        write(runs, tmp_path / name)
    readme = tmp_path / "README.md"
    readme.write_text(f"top\n{ACROSS_BEGIN}\nstale\n{ACROSS_END}\nend\n")
    cmd = [sys.executable, "-m", "hero_sumo.compare", "--across", str(tmp_path / "road_a"), str(tmp_path / "road_b"),
           "--readme", str(readme)]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.strip().splitlines()
    assert lines[0] == "| method | `road_a` | `road_b` |"
    rows = {ln.split(" | ")[0].strip("| "): ln for ln in lines[2:]}
    assert list(rows) == ["hero", "idqn", "rule"]
    assert "2/3 learned" in rows["hero"] and "1/3 learned" in rows["hero"]  # 1.0 and 0.9; 0.85
    assert rows["idqn"].endswith("| — |")  # no idqn runs on road_b
    assert "0.75 (mean of 1 set of skills)" in rows["rule"]
    assert readme.read_text() == f"top\n{ACROSS_BEGIN}\n{res.stdout.strip()}\n{ACROSS_END}\nend\n"
    missing = subprocess.run([sys.executable, "-m", "hero_sumo.compare", "--across", str(tmp_path / "road_c")], cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "road_c/summary.json: no summary" in missing.stderr


def test_an_across_column_gathers_several_comparisons_and_writes_its_own_block(tmp_path):
    from hero_sumo.analysis.report import across_markers
    from hero_sumo.analysis.summary import write

    ACROSS_BEGIN, ACROSS_END = across_markers()

    for name, algo, values, rule in (("first", "hero", [1.0, 0.9, 0.2], 0.75), ("variant", "idqn", [0.9, 0.85], 0.5),
                                     ("again", "hero", [0.0, 0.0, 0.0], 0.5)):
        runs = [_fake_run(tmp_path / name / "runs", algo, s, v, v) for s, v in enumerate(values)]
        (tmp_path / name / "skills").mkdir()
        _rule_file(tmp_path / name, 0, rule)
        write(runs, tmp_path / name)
    begin, end = across_markers("v2")
    readme = tmp_path / "README.md"
    readme.write_text(f"{ACROSS_BEGIN}\nkept\n{ACROSS_END}\n{begin}\nstale\n{end}\n")
    column = "road=" + ",".join(str(tmp_path / n) for n in ("first", "variant", "again"))
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", "--across", column, "--readme", str(readme),
                          "--block", "v2"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.strip().splitlines()
    assert lines[0] == "| method | `road` |"
    rows = {ln.split(" | ")[0].strip("| "): ln for ln in lines[2:]}
    assert list(rows) == ["hero", "idqn", "rule"]
    assert "2/3 learned" in rows["hero"]  # from the first comparison, not the second hero's 0/3
    assert "2/2 learned" in rows["idqn"]
    assert "0.75 (mean of 1 set of skills)" in rows["rule"]
    assert readme.read_text() == f"{ACROSS_BEGIN}\nkept\n{ACROSS_END}\n{begin}\n{res.stdout.strip()}\n{end}\n"
    for bad, why in ((["--across", "=x"], "write DIR or NAME=DIR"),
                     (["--across", str(tmp_path / "first"), f"first={tmp_path / 'again'}"], "two columns named 'first'"),
                     (["--across", str(tmp_path / "first"), "--readme", str(readme), "--block", "v3"], "<!-- v3 table")):
        res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *bad], cwd=ROOT, capture_output=True, text=True,
                             timeout=300)
        assert res.returncode == 2 and why in res.stderr, res.stderr
    assert readme.read_text().count("kept") == 1


def test_a_series_decides_skip_and_resume_when_a_runs_turn_comes(tmp_path, monkeypatch, capsys):
    from hero_sumo.experiments import series as compare

    d1, d2, d3 = (tmp_path / f"hero-s{s}" for s in range(3))
    d3.mkdir()
    (d3 / "config.json").write_text("{}")  # an interrupted run, when the list is made
    launched = []

    class FakeProcess:
        def __init__(self, cmd, stdout, stderr):
            run_dir = Path(cmd[cmd.index("--run-dir") + 1])
            launched.append((run_dir.name, "--resume" in cmd))
            if run_dir == d1:  # meanwhile another series completes d2 and someone removes d3
                d2.mkdir()
                (d2 / "eval.json").write_text("{}")
                (d3 / "config.json").unlink()
            self.returncode = 3 if run_dir == d1 else 0

        def poll(self):
            return self.returncode

    monkeypatch.setattr(compare.subprocess, "Popen", FakeProcess)
    compare._run_jobs([(["x.sumocfg"], d) for d in (d1, d2, d3)], parallel=1)
    assert launched == [("hero-s0", False), ("hero-s2", False)]  # d2 skipped, d3 started afresh
    out = capsys.readouterr().out
    assert "failed (exit 3): see" in out and ".hero-s0.log" in out and out.count("failed") == 1


def test_a_trained_run_is_evaluated_elsewhere_before_the_next_run_starts(tmp_path, monkeypatch, capsys):
    from hero_sumo.experiments import series as compare

    d0, d1, d2 = (tmp_path / f"hero-s{s}" for s in range(3))
    launched = []

    class FakeProcess:
        def __init__(self, cmd, stdout, stderr):
            name = Path(cmd[cmd.index("--run-dir") + 1] if "--run-dir" in cmd else cmd[3]).name
            launched.append((cmd[2], name))
            self.returncode = 0
            if cmd[2] == "hero_sumo.train" and name == "hero-s1":
                self.returncode = 1  # a failed run is not evaluated
            elif cmd[2] == "hero_sumo.train":
                (tmp_path / name).mkdir()
                (tmp_path / name / "eval.json").write_text("{}")

        def poll(self):
            return self.returncode

    monkeypatch.setattr(compare.subprocess, "Popen", FakeProcess)
    compare._run_jobs([(["x.sumocfg"], d) for d in (d0, d1, d2)], parallel=1,
                      then=lambda d: compare._eval_commands(d, ["scenarios/bend_heldout.sumocfg"], 5))
    assert launched == [("hero_sumo.train", "hero-s0"), ("hero_sumo.evaluate", "hero-s0"),
                        ("hero_sumo.train", "hero-s1"), ("hero_sumo.train", "hero-s2"), ("hero_sumo.evaluate", "hero-s2")]
    (d2 / "eval_bend_heldout.json").write_text("{}")
    assert compare._eval_commands(d2, ["scenarios/bend_heldout.sumocfg"], 5) == []  # an evaluation held is not run again
    assert capsys.readouterr().out.count("failed (exit 1)") == 1


def test_the_rule_row_on_a_held_out_scenario_is_measured_with_the_series_env(tmp_path, tiny_skills):
    import shutil

    from hero_sumo.analysis.runs import rule_rows
    from hero_sumo.experiments.series import evaluate_elsewhere

    root = tmp_path / "skills_root"
    (root / "set-0").mkdir(parents=True)
    shutil.copy(tiny_skills, root / "set-0" / "skills.pt")
    out = tmp_path / "cmp"
    evaluate_elsewhere([], [str(ROOT / "scenarios" / "bend_heldout.sumocfg")], out, 1, 1, 1, root,
                       ["--env=shuffle_starts=true", "--mix=scenarios/s_bend.sumocfg"])
    row = json.loads((out / "skills" / "rule-0_bend_heldout.json").read_text())
    assert row["algo"] == "rule" and row["evaluated_on"] == "bend_heldout" and row["skill_set"] == 0
    assert row["shuffle_starts"] is True and row["episodes"] == 1 and row["skills"] == str(root / "set-0" / "skills.pt")
    assert row["rule"] == {"lane_change_speed_max": 0.14}  # which rule measured it (the band since 0.3.3)
    assert row["success_rate"] + row["collision_rate"] + row["off_road_rate"] <= 1.0
    assert [r["skill_set"] for r in rule_rows(out, "bend_heldout")] == [0] and rule_rows(out) == []
