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


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    """With pytest -n (``make test``), the tests that read the smoke run share one process, which
    makes the run once, instead of every process making its own."""
    for item in items:
        if "smoke_run" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("smoke_run"))
