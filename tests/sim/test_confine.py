"""The second wall: once a process is confined to its run directory, SUMO cannot write elsewhere,
even where a scenario's way of making it write is not on the static guard's list. Each test runs
in a fresh process (confinement cannot be undone)."""

import os
import subprocess
import sys
import textwrap

import pytest

from tests.support import MERGE, ROOT

SKILLS = ROOT / "results" / "merge" / "skills" / "set-0" / "skills.pt"


def _confined(tmp_path, body: str) -> str:
    """Run ``body`` in a new process confined to tmp_path/run; its stdout."""
    run = tmp_path / "run"
    code = textwrap.dedent(f"""
        import sys
        from hero_sumo.sim.confine import confine_writes
        why = confine_writes([{str(run)!r}], removable=[{str(tmp_path)!r}], scratch={str(run / '.tmp')!r})
        if why:
            print("SKIP", why)
            sys.exit(0)
    """) + textwrap.dedent(body)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    if out.stdout.startswith("SKIP"):
        pytest.skip(out.stdout.strip())
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_a_confined_process_and_the_processes_it_starts_write_in_the_run_alone(tmp_path):
    run = tmp_path / "run"
    out = _confined(tmp_path, f"""
        import os, subprocess, tempfile
        open({str(run / 'kept.txt')!r}, "w").write("x")
        os.replace({str(run / 'kept.txt')!r}, {str(run / '.tmp' / 'moved.txt')!r})
        print(tempfile.gettempdir())
        try:
            open({str(tmp_path / 'outside.txt')!r}, "w")
        except PermissionError:
            print("refused")
        child = subprocess.run([sys.executable, "-c", "open({str(tmp_path / 'child.txt')!r}, 'w')"], capture_output=True, text=True)
        print("child", child.returncode, "PermissionError" in child.stderr)
    """)
    assert out.split() == [str(run / ".tmp"), "refused", "child", "1", "True"], out
    assert (run / ".tmp" / "moved.txt").read_text() == "x"
    assert not (tmp_path / "outside.txt").exists() and not (tmp_path / "child.txt").exists()


def test_sumo_told_to_write_outside_the_run_refuses_to_start_and_writes_nothing(tmp_path):
    out = _confined(tmp_path, f"""
        import libsumo
        try:
            libsumo.start(["sumo", "-c", {str(MERGE)!r}, "--no-step-log", "--tripinfo-output", {str(tmp_path / 'trips.xml')!r}])
            print("started")
        except libsumo.TraCIException as exc:
            print("refused:", exc)
    """)
    assert out.startswith("refused: Could not build output file") and "Permission denied" in out, out
    assert not (tmp_path / "trips.xml").exists()


def test_train_where_the_static_guard_missed_a_writing_element_is_one_line_and_leaves_nothing(tmp_path):
    """With the static guard switched off in the process, as for a way to write that nobody
    listed: the OS refuses SUMO the file, train says so in one line, the failed start leaves no run."""
    scen = tmp_path / "scen"
    scen.mkdir()
    (scen / "merge.rou.xml").write_bytes((MERGE.parent / "merge.rou.xml").read_bytes())
    net = MERGE.parent.parent / "networks" / "two_lane.net.xml"
    (scen / "merge.sumocfg").write_text(MERGE.read_text().replace("../networks/two_lane.net.xml", str(net)).replace(
        "</input>", '<additional-files value="out.add.xml"/></input>'))
    (scen / "out.add.xml").write_text(f'<additional><edgeData id="e" file="{tmp_path / "stolen.xml"}"/></additional>')
    site = tmp_path / "site"  # imported by every Python process started with it on the path: the workers too
    site.mkdir()
    (site / "sitecustomize.py").write_text("import hero_sumo.sim.scenario_guard as guard\nguard.refusal = lambda root, what: None\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    run = tmp_path / "runs" / "r"
    out = subprocess.run([sys.executable, "-m", "hero_sumo.train", str(scen / "merge.sumocfg"), "--preset", "smoke", "--skills",
                          str(SKILLS), "--run-dir", str(run), "--no-progress"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    if "note: writes are not confined" in out.stdout:
        pytest.skip(out.stdout.strip())
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(err) == 1, out.stdout[-2000:] + out.stderr[-2000:]
    assert "stolen.xml" in err[0] and "Permission denied" in err[0], err
    assert not (tmp_path / "stolen.xml").exists() and not run.exists() and (tmp_path / "runs").is_dir()
