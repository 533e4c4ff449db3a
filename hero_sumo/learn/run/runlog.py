"""What a run writes as it goes: ``metrics.csv`` (one row per episode of each stage),
``validation.csv`` (one row per greedy validation), TensorBoard events, and ``curves.png``.

Both CSV files are append-only and flushed per row; on ``--resume`` the rows written after the
last checkpoint are dropped first (atomically), so a resumed run has no duplicated or missing rows.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from hero_sumo.rundir import RunDir, atomic_text

METRIC_FIELDS = ["stage", "episode", "reward", "collision", "success", "off_road", "mean_speed", "length", "time_s",
                 "worker_failed", "critic_loss", "actor_loss", "opp_loss", "opp_acc", "policy_entropy", "epsilon", "value_loss",
                 "bc_loss", "alpha", "mean_abs_deviation", "lane_change_success", "lane_change_fail",
                 "explore_floor", "scripted_partners", "scripted",  # the episode's plan (learn/run/curriculum.py): the
                 # probability that a partner is scripted, and how many were
                 # per role: the options chosen in the episode and the lane changes' outcomes (EpisodeStats)
                 *[f"{r}_{o}" for r in ("merger", "partner")
                   for o in ("keep_lane", "slow_down", "accelerate", "lane_change", "lc_success", "lc_fail")]]
VALIDATION_FIELDS = ["stage", "episode", "val_success", "val_collision", "val_off_road", "val_reward", "score", "best",
                     "time_s"]


def validation_row(stage: str, episode: int, metrics: dict, score: float, best: float, **more) -> dict:
    """One row of validation.csv from a greedy validation's metrics."""
    return {"stage": stage, "episode": episode, "val_success": metrics["success_rate"],
            "val_collision": metrics["collision_rate"], "val_off_road": metrics["off_road_rate"],
            "val_reward": metrics["mean_episode_reward"], "score": score, "best": best, **more}


class _Csv:
    def __init__(self, path: Path, fields: list[str]):
        new = not path.exists()
        if not new:  # a resumed run keeps the columns it was started with (rows stay aligned)
            with open(path, newline="") as fh:
                fields = next(csv.reader(fh), None) or fields
        self.path, self.fields = path, fields
        self.fh = open(path, "a", newline="")
        self.writer = csv.DictWriter(self.fh, fieldnames=fields, extrasaction="ignore")
        if new:
            self.writer.writeheader()
            self.fh.flush()

    def row(self, row: dict) -> None:
        self.writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
        self.fh.flush()


class RunLog:
    """metrics.csv, validation.csv and TensorBoard of one run directory."""

    def __init__(self, run_dir: Path):
        run = RunDir(run_dir)
        self.metrics = _Csv(run.metrics, METRIC_FIELDS)
        self.validation = _Csv(run.validation, VALIDATION_FIELDS)
        from torch.utils.tensorboard import SummaryWriter

        self.tb = SummaryWriter(str(run.tb))

    def row(self, row: dict) -> None:
        """One episode."""
        self.metrics.row(row)
        self._tb(row, "")

    def val_row(self, row: dict) -> None:
        """One greedy validation."""
        self.validation.row(row)
        self._tb(row, "validation/")

    def _tb(self, row: dict, prefix: str) -> None:
        step = row.get("episode", 0)
        for k, v in row.items():
            if isinstance(v, (int, float, bool)) and not isinstance(v, str) and k != "episode":
                self.tb.add_scalar(f"{prefix}{row.get('stage', 'train')}/{k}", float(v), step)

    def close(self) -> None:
        self.metrics.fh.close()
        self.validation.fh.close()
        self.tb.close()


def truncate_rows(path: Path, keep) -> None:
    """Keep only the rows for which ``keep(row)`` holds (rewritten atomically), e.g. the rows up
    to the last checkpoint before a resume. A last row cut short (no line end: the process was
    killed while writing it) is dropped whatever ``keep`` says."""
    if not path.exists():
        return
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    fields = reader.fieldnames or []
    rows = [r for r in reader if None not in r.values() and None not in r and keep(r)]
    out = io.StringIO(newline="")
    w = csv.DictWriter(out, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    atomic_text(path, out.getvalue())


def read_rows(path: Path, stage: str | None = None) -> list[dict]:
    if not Path(path).exists():
        return []
    with open(path, newline="") as fh:
        return [r for r in csv.DictReader(fh) if stage is None or r["stage"] == stage]


def _lane_change_rate(row: dict, role: str) -> float:
    """The fraction of ``role``'s decisions in an episode that chose a lane change (NaN: no record)."""
    try:
        counts = [float(row[f"{role}_{o}"]) for o in ("keep_lane", "slow_down", "accelerate", "lane_change")]
    except (KeyError, TypeError, ValueError):
        return float("nan")
    return counts[3] / sum(counts) if sum(counts) else float("nan")


def plot_curves(run_dir) -> Path:
    """curves.png: success, collision, reward and opponent-model accuracy over stage-2 episodes
    (rolling mean of 25), with the greedy validations on the success panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    run = RunDir(run_dir)
    rows = read_rows(run.metrics, "option")
    val = [(int(r["episode"]), float(r["val_success"])) for r in read_rows(run.validation, "option")]
    fig, axes = plt.subplots(1, 5, figsize=(20, 3.2))
    if rows:
        ep = np.array([int(r["episode"]) for r in rows])
        for ax, key, label in zip(axes, ["success", "merger_lc_rate", "collision", "reward", "opp_acc"],
                                  ["merge success", "the merger's lane-change rate (of its decisions)", "collision",
                                   "episode reward", "opponent-model accuracy"], strict=True):
            if key in ("success", "collision"):
                vals = np.array([1.0 if r[key] in ("True", "1", "1.0") else 0.0 for r in rows])
            elif key == "merger_lc_rate":
                vals = np.array([_lane_change_rate(r, "merger") for r in rows], dtype=float)
            else:
                vals = np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows], dtype=float)
            w = min(25, len(vals))
            smooth = np.convolve(np.nan_to_num(vals), np.ones(w) / w, mode="valid")
            ax.plot(ep, vals, ".", alpha=0.2, color="gray")
            ax.plot(ep[w - 1:], smooth)
            ax.set_title(label)
            ax.set_xlabel("episode")
            if key == "success" and val:
                ax.plot(*zip(*sorted(val), strict=True), "o-", label="validation (greedy)")
                ax.legend(fontsize=7)
    fig.tight_layout()
    out = run.curves
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
