"""Integrity a user can check: every checkpoint and skills file carries its SHA-256 and is refused
when its bytes no longer match; a checkpoint is read only as the method that wrote it; files get
the umask's permissions; a run directory has one trainer; a resume drops a row cut short."""

import csv
import io
import os
import stat

import pytest
import torch

from hero_sumo import rundir
from hero_sumo.learn.checkpoints import CorruptCheckpoint, atomic_save, safe_load
from hero_sumo.rundir import RunDir, RunLocked


def _save(path, episode=3):
    return atomic_save({"algo": "hero", "episode": episode, "learner": {"w": torch.arange(64.0)}}, path)


def test_one_flipped_byte_is_refused_naming_the_file_and_a_file_without_a_digest_still_reads(tmp_path):
    path = _save(tmp_path / "c.pt")
    assert rundir.digest_path(path).read_text().split()[0] == rundir.sha256_bytes(path.read_bytes())
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01  # inside the tensor's bytes: torch itself would load this silently
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptCheckpoint, match=r"c\.pt: its content does not match the SHA-256 in c\.pt\.sha256"):
        safe_load(path)
    rundir.digest_path(path).unlink()  # a file written before digests: read as it is
    assert torch.load(io.BytesIO(bytes(data)), weights_only=True)["episode"] == 3
    assert safe_load(path)["episode"] == 3


def test_files_are_written_with_the_umasks_permissions_and_leave_no_temporary_file(tmp_path):
    old = os.umask(0o022)
    try:
        files = [_save(tmp_path / "c.pt"), rundir.atomic_json({"a": 1}, tmp_path / "e.json"),
                 rundir.atomic_text(tmp_path / "t.md", "x")]
    finally:
        os.umask(old)
    for f in [*files, rundir.digest_path(files[0])]:
        assert stat.S_IMODE(f.stat().st_mode) == 0o644, f  # readable by another user, as the umask says
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pt", "c.pt.sha256", "e.json", "t.md"]


def test_a_failed_write_leaves_the_old_file_whole(tmp_path):
    path = rundir.atomic_json({"v": 1}, tmp_path / "eval.json")

    def fail(fh):
        fh.write(b'{"v": 2')
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        rundir.atomic_write(path, fail)
    assert path.read_text() == '{\n  "v": 1\n}' and sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]


def test_a_second_trainer_on_the_same_run_directory_is_refused_and_the_lock_goes_with_the_first(tmp_path):
    run = RunDir(tmp_path / "run")
    with run.lock():
        with pytest.raises(RunLocked, match="another process is training this run"):
            with RunDir(tmp_path / "run").lock():
                pass
    with run.lock():  # released when the first ended
        pass


def test_a_resume_drops_a_metrics_row_cut_short(tmp_path):
    from hero_sumo.learn.run.runlog import truncate_rows

    f = tmp_path / "metrics.csv"
    f.write_text("stage,episode,reward,success\r\noption,1,0.5,True\r\noption,2,0.25,False\r\noption,3,0.7")
    truncate_rows(f, lambda r: int(r["episode"]) <= 5)
    with open(f, newline="") as fh:
        assert [r["episode"] for r in csv.DictReader(fh)] == ["1", "2"]
    f.write_text("stage,episode,reward,success\r\noption,1,0.5,True\r\noption,2,0.25\r\n")  # a row with a field missing
    truncate_rows(f, lambda r: True)
    with open(f, newline="") as fh:
        assert [r["episode"] for r in csv.DictReader(fh)] == ["1"]


def test_a_checkpoint_of_another_method_is_refused_before_it_is_evaluated(tmp_path):
    from hero_sumo.learn.run.config import make_config
    from hero_sumo.learn.run.evaluation import check_algo

    cfg = make_config("merge", algo="hero")
    with pytest.raises(ValueError, match="a checkpoint of hero-noom, where the run's config.json says hero"):
        check_algo({"algo": "hero-noom"}, cfg, tmp_path / "best.pt")
    check_algo({"algo": "hero"}, cfg, tmp_path / "best.pt")


def test_a_skills_file_that_is_not_one_is_refused_naming_what_it_holds(tmp_path):
    from hero_sumo.learn.skills import load_skills

    policy = _save(tmp_path / "policy.pt")
    with pytest.raises(CorruptCheckpoint, match="not a skills file .* it holds a policy checkpoint"):
        load_skills(policy)
    odd = atomic_save({"sac_config": {"no_such_option": 1}, "encoder": {}, "actor": {}}, tmp_path / "odd.pt")
    with pytest.raises(CorruptCheckpoint, match="a skills file this version cannot read"):
        load_skills(odd)


def _train_main(capsys, *argv):
    from hero_sumo import train

    code = train.main(["merge", "--preset", "smoke", "--no-progress", *map(str, argv)])
    return code, capsys.readouterr().err


def test_train_on_a_run_directory_another_process_trains_is_one_line(tmp_path, capsys):
    with RunDir(tmp_path / "run").lock():
        code, err = _train_main(capsys, "--run-dir", tmp_path / "run")
    assert code == 2 and "another process is training this run" in err and err.count("\n") == 1


def test_resuming_a_run_as_another_method_is_one_line_and_changes_nothing(tmp_path, capsys):
    from hero_sumo.learn.run.config import config_to_json, make_config

    run = tmp_path / "run"
    rundir.atomic_json(config_to_json(make_config("merge", "smoke", algo="hero")), RunDir(run).config)
    before = RunDir(run).config.read_bytes()
    code, err = _train_main(capsys, "--algo", "maac", "--resume", "--run-dir", run)
    assert code == 2 and "the run trains hero; resume it with --algo hero" in err and err.count("\n") == 1
    assert RunDir(run).config.read_bytes() == before


def test_resuming_without_naming_the_method_resumes_the_runs_own(tmp_path, capsys, monkeypatch):
    from hero_sumo.learn.run import trainer
    from hero_sumo.learn.run.config import config_to_json, make_config

    run = tmp_path / "run"
    rundir.atomic_json(config_to_json(make_config("merge", "smoke", algo="maac")), RunDir(run).config)
    seen = []
    monkeypatch.setattr(trainer, "train", lambda cfg, *a, **k: seen.append(cfg.algo) or {"episodes": 0})
    code, err = _train_main(capsys, "--resume", "--run-dir", run)
    assert code == 0 and seen == ["maac"], err


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), PermissionError(13, "Permission denied")])
def test_a_full_disk_or_a_read_only_folder_is_one_line_and_leaves_no_half_written_file(tmp_path, capsys, monkeypatch, error):
    """(As root, chmod does not stop a write: the error is raised where the write would fail.)"""
    from hero_sumo.learn.run import trainer

    def refuse(obj, path):
        raise type(error)(error.errno, error.strerror, str(path))

    monkeypatch.setattr(trainer, "atomic_json", refuse)
    code, err = _train_main(capsys, "--run-dir", tmp_path / "run")
    assert code == 2 and f"config.json: {error.strerror}" in err and err.count("\n") == 1
    assert "Traceback" not in err and not RunDir(tmp_path / "run").config.exists()


def test_a_skills_file_that_is_a_checkpoint_is_refused_before_a_run_directory_exists(tmp_path, capsys):
    policy = _save(tmp_path / "policy.pt")
    code, err = _train_main(capsys, "--skills", policy, "--run-dir", tmp_path / "run")
    assert code == 2 and "not a skills file" in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()


def test_a_start_that_fails_before_its_first_episode_leaves_nothing_to_resume(tmp_path, capsys, monkeypatch, tiny_skills):
    from hero_sumo.learn.run import trainer
    from hero_sumo.sim.sumo import SumoError

    def refuse(*a, **k):
        raise SumoError("SUMO failed in 'load': the net has no lanes")

    monkeypatch.setattr(trainer, "option_env", refuse)
    code, err = _train_main(capsys, "--skills", tiny_skills, "--workers", "0", "--run-dir", tmp_path / "run")
    assert code == 2 and "SUMO stopped (SUMO failed in 'load'" in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists()  # a second try needs no --resume
    started = tmp_path / "started"
    started.mkdir()  # a folder the user made: kept, and only what the failed start wrote in it
    code, err = _train_main(capsys, "--skills", tiny_skills, "--workers", "0", "--run-dir", started)
    assert code == 2 and started.is_dir() and not RunDir(started).is_started()
    monkeypatch.undo()
    code, err = _train_main(capsys, "--skills", tiny_skills, "--workers", "0", "--episodes", "2", "--run-dir", started)
    assert code == 0, err
