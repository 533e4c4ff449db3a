"""The ablation table: seeds as rows, variants as columns, each cell the greedy success of the best
and of the last checkpoint on the 100 evaluation episodes; then per variant the runs that learned
(best checkpoint >= 0.8), the IQM with its 95% interval and the mean stage-2 time.

    .venv/bin/python results/merge_ablation/table.py          (from the repository root)

Writes results/merge_ablation/table.md and prints it; the seeds of the merge comparison
(results/merge, the protocol before 0.3) are in its "before" column, where they exist.
"""

from __future__ import annotations

import json
from pathlib import Path

from hero_sumo.analysis.stats import interval_stats

HERE = Path(__file__).resolve().parent
VARIANTS = [("before", "results/merge (expectation target)"), ("baseline", "paper target, no curriculum, no floor"),
            ("floor", "+ exploration floor"), ("curriculum", "+ merger-first curriculum"), ("both", "floor + curriculum")]


def _run(variant: str, seed: int):
    d = HERE.parent / "merge" / f"hero-s{seed}" if variant == "before" else HERE / variant / f"hero-s{seed}"
    if not (d / "eval.json").exists():
        return None
    best = json.loads((d / "eval.json").read_text())
    last = json.loads((d / "eval_last.json").read_text()) if (d / "eval_last.json").exists() else best
    return best["success_rate"], last["success_rate"], best.get("timings", {}).get("stage2_s")


def main() -> str:
    seeds = sorted({int(p.name.split("-s")[1]) for v, _ in VARIANTS[1:] for p in (HERE / v).glob("hero-s*")
                    if (p / "eval.json").exists()})
    runs = {(v, s): _run(v, s) for v, _ in VARIANTS for s in seeds}
    lines = ["| seed (skill set) | " + " | ".join(f"{v}: {what}" for v, what in VARIANTS) + " |",
             "|---|" + "---|" * len(VARIANTS)]
    for s in seeds:
        cells = [("—" if runs[v, s] is None else f"{runs[v, s][0]:.2f} / {runs[v, s][1]:.2f}") for v, _ in VARIANTS]
        lines.append(f"| {s} ({s % 3}) | " + " | ".join(cells) + " |")
    for label, fn in (("learned (best ≥ 0.8)", lambda r: f"{sum(x[0] >= 0.8 for x in r)}/{len(r)}"),
                      ("success IQM [95% CI], best", lambda r: _iqm([x[0] for x in r])),
                      ("success IQM [95% CI], last", lambda r: _iqm([x[1] for x in r])),
                      ("stage 2 (s, mean)", lambda r: f"{sum(x[2] for x in r) / len(r):.0f}" if all(x[2] for x in r) else "—")):
        cells = []
        for v, _ in VARIANTS:
            r = [runs[v, s] for s in seeds if runs[v, s] is not None]
            cells.append(fn(r) if r else "—")
        lines.append(f"| **{label}** | " + " | ".join(cells) + " |")
    lines += ["", "The merger's lane-change rate (share of its decisions that chose a lane change, exploring) in "
              "episodes 1–100 / 501–600 of training:", "",
              "| seed | " + " | ".join(v for v, _ in VARIANTS) + " |", "|---|" + "---|" * len(VARIANTS)]
    for s in seeds:
        lines.append(f"| {s} | " + " | ".join(_lc_rates(v, s) for v, _ in VARIANTS) + " |")
    text = "\n".join(lines) + "\n"
    (HERE / "table.md").write_text(text)
    return text


def _lc_rates(variant: str, seed: int) -> str:
    import csv

    d = HERE.parent / "merge" / f"hero-s{seed}" if variant == "before" else HERE / variant / f"hero-s{seed}"
    if not (d / "eval.json").exists():  # a run still training: nothing to report yet
        return "—"
    with open(d / "metrics.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["stage"] == "option"]
    names = ("keep_lane", "slow_down", "accelerate", "lane_change")
    if not rows or f"merger_{names[0]}" not in rows[0]:
        return "n/a"  # a run of before the role diagnostics

    def rate(lo, hi):
        counts = [sum(int(r[f"merger_{n}"] or 0) for r in rows if lo <= int(r["episode"]) <= hi) for n in names]
        return counts[3] / sum(counts) if sum(counts) else float("nan")

    return f"{rate(1, 100):.2f} / {rate(501, 600):.2f}"


def _iqm(values) -> str:
    st = interval_stats(values)
    return f"{st['iqm']:.2f} [{st['iqm_ci95'][0]:.2f}, {st['iqm_ci95'][1]:.2f}]"


if __name__ == "__main__":
    print(main())
