"""The final checkpoint selection (learn/run/selection.py): which checkpoints it keeps, what it
chooses and what it writes, with the greedy validation replaced by known scores."""

import json

import pytest
import torch

from hero_sumo.learn.checkpoints import atomic_save, safe_load
from hero_sumo.learn.run import selection
from hero_sumo.learn.run.config import make_config
from hero_sumo.learn.run.selection import Candidates, checkpoint_score, select_best
from tests.support import MERGE


def _ckpt(episode, score=0.0):
    return {"algo": "hero", "episode": episode, "best": score, "learner": {"w": torch.full((2,), float(episode))}}


def _metrics(success, collision=None):
    collision = 1.0 - success if collision is None else collision
    return {"success_rate": success, "collision_rate": collision, "off_road_rate": 0.0, "mean_episode_reward": 0.0}


def test_candidates_keep_the_best_few_by_score_and_delete_the_rest(tmp_path):
    c = Candidates(tmp_path, keep=2)
    for ep, score in [(50, 0.1), (100, 0.5), (150, 0.3), (200, 0.5), (250, -0.2)]:
        c.offer(ep, score, _ckpt(ep))
    assert c.ranked() == [100, 200]  # equal scores: the earlier first, as the periodic best.pt is kept
    folder = tmp_path / "checkpoints" / "candidates"
    assert sorted(p.name for p in folder.glob("*.pt")) == ["ep-000100.pt", "ep-000200.pt"]
    assert sorted(p.name for p in folder.glob("*.sha256")) == ["ep-000100.pt.sha256", "ep-000200.pt.sha256"]
    assert safe_load(c.files()[0])["score"] == 0.5 and float(safe_load(c.files()[1])["learner"]["w"][0]) == 200.0
    again = Candidates(tmp_path, keep=2)  # a resumed run reads them back
    assert again.ranked() == [100, 200]
    again.retain({100, 150})  # validations after the resume point are repeated: their files go
    assert again.ranked() == [100] and not (folder / "ep-000200.pt").exists()
    assert not (folder / "ep-000200.pt.sha256").exists()  # a dropped candidate leaves no digest behind
    off = Candidates(tmp_path / "off", keep=0)
    off.offer(10, 1.0, _ckpt(10))
    assert off.ranked() == [] and not (tmp_path / "off" / "checkpoints" / "candidates").exists()


def _run_dir(tmp_path, offered, last_episode):
    run = tmp_path / "run"
    c = Candidates(run, keep=3)
    for ep, score in offered:
        c.offer(ep, score, _ckpt(ep, score))
    atomic_save(_ckpt(last_episode), run / "checkpoints" / "last.pt")
    atomic_save(_ckpt(offered[0][0]), run / "checkpoints" / "best.pt")
    return run


def test_the_second_look_chooses_by_its_own_episodes_and_considers_the_last_checkpoint(tmp_path, monkeypatch):
    run = _run_dir(tmp_path, [(250, 0.7), (300, 0.2), (400, 0.4), (450, 0.1)], last_episode=600)
    second = {250: 0.55, 400: 0.6, 300: 0.5, 600: 0.83}  # the last checkpoint was never a candidate
    seen = []

    def fake(cfg, skills_path, files):
        seen.extend(files)
        return [_metrics(second[int(safe_load(f)["episode"])]) for f in files]

    monkeypatch.setattr(selection, "_validate_files", fake)
    cfg = make_config(str(MERGE), select_top=3, select_episodes=5)
    record = select_best(run, cfg, tmp_path / "skills.pt")
    assert [int(safe_load(f)["episode"]) for f in seen] == [250, 400, 300, 600]  # the 3 best by validation + last
    assert record["chosen_episode"] == 600 and record["seeds"] == [70_000, 70_004]
    best = safe_load(run / "checkpoints" / "best.pt")
    assert best["episode"] == 600 and best["selected_from"] == "last.pt" and float(best["learner"]["w"][0]) == 600.0
    assert best["best"] == pytest.approx(checkpoint_score(_metrics(0.83)))
    on_disk = json.loads((run / "selection.json").read_text())
    assert [(r["episode"], r["val_score"]) for r in on_disk["candidates"]] == [(250, 0.7), (400, 0.4), (300, 0.2), (600, None)]
    assert on_disk["candidates"][0]["score"] == pytest.approx(0.1)  # 0.55 success, 0.45 collisions


def test_a_candidate_can_win_and_selection_off_or_one_checkpoint_changes_nothing(tmp_path, monkeypatch):
    run = _run_dir(tmp_path, [(100, 0.1), (200, 0.3)], last_episode=200)  # the last is a candidate: 2 files
    monkeypatch.setattr(selection, "_validate_files",
                        lambda cfg, sp, files: [_metrics(0.9 if safe_load(f)["episode"] == 100 else 0.4) for f in files])
    assert select_best(run, make_config(str(MERGE), select_top=3, select_episodes=5), "s.pt")["chosen_episode"] == 100
    best = safe_load(run / "checkpoints" / "best.pt")
    assert best["episode"] == 100 and best["selected_from"] == "candidates/ep-000100.pt"
    before = (run / "checkpoints" / "best.pt").read_bytes()
    assert select_best(run, make_config(str(MERGE), select_top=0), "s.pt") is None
    alone = _run_dir(tmp_path / "alone", [(100, 0.1)], last_episode=100)
    assert select_best(alone, make_config(str(MERGE), select_episodes=5), "s.pt") is None
    assert (run / "checkpoints" / "best.pt").read_bytes() == before


def test_a_run_of_before_the_selection_reads_back_without_it():
    from hero_sumo.learn.run.config import config_from_json, config_to_json

    d = config_to_json(make_config(str(MERGE)))
    assert d["select_top"] == 3 and d["select_episodes"] == 100
    del d["select_top"], d["select_episodes"]
    assert config_from_json(d).select_top == 0


def test_selection_episodes_that_would_reuse_the_evaluation_seeds_are_refused():
    with pytest.raises(ValueError, match="select_episodes must be between 0 and 30000"):
        make_config(str(MERGE), select_episodes=30_001)
    with pytest.raises(ValueError, match="val_episodes"):
        make_config(str(MERGE), val_episodes=-1)


def test_select_from_handover_admits_only_checkpoints_after_the_last_scripted_partner():
    from hero_sumo.learn.run.curriculum import last_scripted_episode, scripted_share
    from hero_sumo.learn.run.selection import first_candidate_episode

    cfg = make_config(str(MERGE), episodes=600, curriculum="merger-first:0.25", select_from="handover")
    assert last_scripted_episode(cfg) == 150 and first_candidate_episode(cfg) == 151  # s_bend_fixed's episode 150 is out
    gradual = make_config(str(MERGE), episodes=600, curriculum="merger-first:0.25:0.25", select_from="handover")
    assert scripted_share(gradual, 299) > 0.0 and scripted_share(gradual, 300) == 0.0
    assert first_candidate_episode(gradual) == 300
    assert first_candidate_episode(make_config(str(MERGE), episodes=600, curriculum="none", select_from="handover")) == 1
    assert first_candidate_episode(make_config(str(MERGE), episodes=600, curriculum="merger-first:0.25",
                                               select_from="start")) == 1
    assert make_config(str(MERGE)).select_from == "handover"  # the default
    with pytest.raises(ValueError, match="select_from must be one of start, handover"):
        make_config(str(MERGE), select_from="after")
