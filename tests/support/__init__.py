"""What the tests share: the repository's paths and small scenarios built with SUMO's own netconvert
(``tests.support.scenarios``); the import graph's layers (``tests.support.layers``)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MERGE = ROOT / "scenarios" / "merge.sumocfg"
