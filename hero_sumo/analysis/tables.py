"""The comparison's markdown tables: per method, across scenarios, on a held-out scenario, and tuning."""

from __future__ import annotations

from hero_sumo.analysis.runs import ordered, tuning_name


def with_ci(x: dict, key: str, digits: int) -> str:
    lo, hi = x[key + "_ci95" if key == "iqm" else "ci95"]
    return f"{x[key]:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(summary: dict) -> str:
    head = ("| method | runs | success IQM [95% CI] | success mean [95% CI] | last ckpt: success IQM | learned (best / last) "
            "| collision mean | off-road mean | speed (m/s) | episode reward | P(HERO > method) [95% CI] |")
    lines = [head, "|" + "---|" * 11]
    for algo in ordered(summary["algos"]):
        s = summary["algos"][algo]
        last = s.get("last")
        p = summary["prob_improvement"].get(f"hero>{algo}")
        cells = [algo, f"{len(s['seeds'])}" + (" skill sets" if s.get("seeds_are") else ""),
                 with_ci(s["success_rate"], "iqm", 2), with_ci(s["success_rate"], "mean", 2),
                 with_ci(last["success_rate"], "iqm", 2) if last else "—",
                 f"{s['learned_fraction']:.1f} / {last['learned_fraction']:.1f}" if last else f"{s['learned_fraction']:.1f}",
                 with_ci(s["collision_rate"], "mean", 2), with_ci(s["off_road_rate"], "mean", 2),
                 f"{s['mean_speed']['mean']:.3f}", f"{s['mean_episode_reward']['mean']:.1f}",
                 f"{p['p']:.2f} [{p['ci95'][0]:.2f}, {p['ci95'][1]:.2f}]" if p else "—"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def across_table(summaries: dict[str, dict]) -> str:
    """One row per method, one column per comparison: success IQM [95% CI] and how many runs
    learned; the rule policy's cell is its mean over the sets of skills."""
    names = list(summaries)
    lines = ["| method | " + " | ".join(f"`{n}`" for n in names) + " |", "|" + "---|" * (len(names) + 1)]
    for algo in ordered({a for s in summaries.values() for a in s["algos"]}):
        cells = []
        for n in names:
            s = summaries[n]["algos"].get(algo)
            if s is None:
                cells.append("—")
            elif s.get("seeds_are"):
                k = len(s['seeds'])
                cells.append(f"{s['success_rate']['mean']:.2f} (mean of {k} set{'s' * (k != 1)} of skills)")
            else:
                runs = len(s["seeds"])
                learned = round(s["learned_fraction"] * runs)
                cells.append(f"{with_ci(s['success_rate'], 'iqm', 2)}, {learned}/{runs} learned")
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def transfer_table(stem: str, res: dict) -> str:
    lines = [f"On `{stem}` (not trained on):", "",
             "| method | runs | success IQM [95% CI] | success mean [95% CI] | learned | collision mean | off-road mean |",
             "|---|---|---|---|---|---|---|"]
    for algo in ordered(res):
        s = res[algo]
        lines.append(f"| {algo} | {len(s['seeds'])}{' skill sets' if s.get('seeds_are') else ''} | "
                     f"{with_ci(s['success_rate'], 'iqm', 2)} | {with_ci(s['success_rate'], 'mean', 2)} | {s['learned_fraction']:.1f} | "
                     f"{with_ci(s['collision_rate'], 'mean', 2)} | {with_ci(s['off_road_rate'], 'mean', 2)} |")
    return "\n".join(lines)


def tuning_table(record: dict) -> str:
    """A markdown table of a tuning.json: each family's score at every learning rate of the grid,
    at its knob's alternative, and the values chosen (a score per tuning seed)."""

    def scores(fam, values):
        return "/".join(f"{x:.2f}" for x in record["runs"].get(tuning_name(fam, values), [])) or "—"

    head = " | ".join(f"lr {lr:g}" for lr in record["lr_grid"])
    rows = [f"| method | {head} | knob: alternative at the best lr | chosen |", "|---" * (len(record["lr_grid"]) + 3) + "|"]
    for fam, chosen in record["chosen"].items():
        keys, knob = record["lr_keys"][fam], record["knobs"][fam]
        lrs = [scores(fam, {k: lr for k in keys}) for lr in record["lr_grid"]]
        alt = scores(fam, {**{k: chosen[k] for k in keys}, knob["key"]: knob["alternative"]})
        values = ", ".join(f"{k}={v:g}" for k, v in chosen.items())
        rows.append(f"| {fam} | {' | '.join(lrs)} | {knob['key']}={knob['alternative']:g} (default {knob['default']:g}): {alt} | {values} |")
    return "\n".join(rows)
