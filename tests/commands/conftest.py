import subprocess
import sys

import pytest

from tests.support import MERGE, ROOT


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """One smoke-preset run of the train CLI, shared by the tests that read what it writes."""
    run_dir = tmp_path_factory.mktemp("runs") / "smoke"
    out = subprocess.run([sys.executable, "-m", "hero_sumo.train", str(MERGE), "--preset", "smoke", "--run-dir", str(run_dir),
                          "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return run_dir


# the smoke series: two sets of skills trained by the series, two runs of hero (run s on skills s)
SERIES_ARGS = ["--train", str(MERGE), "--algos", "hero", "--seeds", "2", "--skill-sets", "2", "--eval-episodes", "2",
               "--episodes", "2", "--train-arg=--preset=smoke", "--parallel", "2"]


@pytest.fixture(scope="session")
def smoke_series(tmp_path_factory):
    """One smoke series of ``compare --train`` (SERIES_ARGS), shared by the tests that read it or
    run the same series another way (on Ray)."""
    out = tmp_path_factory.mktemp("series") / "series"
    res = subprocess.run([sys.executable, "-m", "hero_sumo.compare", *SERIES_ARGS, "--out", str(out)], cwd=ROOT,
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    return out


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    """With pytest -n (``make test``), the tests that read a shared run or series share one
    process, which makes it once, instead of every process making its own (the series' tests join
    the Ray tests' process: one of them runs the series on Ray)."""
    for item in items:
        names = getattr(item, "fixturenames", ())
        if "smoke_run" in names:
            item.add_marker(pytest.mark.xdist_group("smoke_run"))
        elif "smoke_series" in names:
            item.add_marker(pytest.mark.xdist_group("ray"))
