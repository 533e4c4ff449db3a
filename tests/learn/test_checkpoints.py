"""Checkpoints: written atomically, read with weights_only, and a damaged one is one clear error."""

import io
import shutil
import subprocess
import sys

import pytest
import torch

from hero_sumo.learn.checkpoints import CorruptCheckpoint, atomic_save, checkpoint_file, safe_load
from tests.support import ROOT


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "good.pt"
    atomic_save({"learner": {"w": torch.arange(1000, dtype=torch.float32)}, "episode": 7}, path)
    return path


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage", "pickle"])
def test_a_damaged_checkpoint_is_a_corrupt_checkpoint_error_naming_the_file_and_never_advising_unsafe_loading(good, damage):
    data = good.read_bytes()
    bad = good.with_name(f"{damage}.pt")
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        bad.write_bytes(b"")
    elif damage == "garbage":
        bad.write_bytes(b"not a checkpoint at all\n" * 10)
    else:  # a file that would run code if loaded with weights_only=False
        torch.save({"x": io.StringIO("code")}, bad)
    with pytest.raises(CorruptCheckpoint) as err:
        safe_load(bad)
    message = str(err.value)
    assert str(bad) in message and "weights_only" not in message and "\n" not in message
    assert safe_load(good)["episode"] == 7  # the good one still reads


def test_safe_load_still_reads_weights_sent_as_bytes(good):
    assert safe_load(io.BytesIO(good.read_bytes()))["episode"] == 7


def test_a_missing_checkpoint_names_the_ones_the_run_has(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    with pytest.raises(FileNotFoundError, match="it has none"):
        checkpoint_file(tmp_path, "best")
    (tmp_path / "checkpoints" / "best.pt").write_bytes(b"x")
    assert checkpoint_file(tmp_path, "best").name == "best.pt"
    with pytest.raises(FileNotFoundError, match="it has best.pt; use --checkpoint best"):
        checkpoint_file(tmp_path, "last")


def test_evaluate_on_a_truncated_policy_pt_is_one_line_and_exit_2(tmp_path):
    run = tmp_path / "hero-s0"
    shutil.copytree(ROOT / "results" / "merge" / "hero-s0", run)  # a committed run: its policy.pt alone
    best = run / "checkpoints" / "policy.pt"
    best.write_bytes(best.read_bytes()[:1000])
    res = subprocess.run([sys.executable, "-m", "hero_sumo.evaluate", str(run), "--episodes", "1",
                          "--skills", str(ROOT / "results/merge/skills/set-0/skills.pt")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "policy.pt" in res.stderr and "Traceback" not in res.stderr
    assert not (run / "eval_1ep.json").exists()  # nothing written
