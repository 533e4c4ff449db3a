#!/usr/bin/env bash
# The merge ablation of issue 27: HERO on merge, seed s on the merge comparison's skill set s mod 3,
# 600 stage-2 episodes, the tuned defaults; one variant per folder. Resumable: a complete run
# (eval.json) is skipped, a stopped one resumed. Run from the repository root.
set -u
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
declare -A FLAGS=(
  [baseline]="--curriculum none --explore-floor 0"
  [floor]="--curriculum none --explore-floor 0.2,0.05,0.5"
  [curriculum]="--curriculum merger-first --explore-floor 0"
  [both]="--curriculum merger-first --explore-floor 0.2,0.05,0.5"
)
ORDER=${ORDER:-"both:1 floor:1 baseline:1 both:7 floor:7 baseline:7 both:8 floor:8 baseline:8 curriculum:1 curriculum:7 curriculum:8 both:0 both:2"}
for job in $ORDER; do
  v=${job%%:*}; s=${job##*:}
  dir=results/merge_ablation/$v/hero-s$s
  [ -f "$dir/eval.json" ] && continue
  resume=""; [ -f "$dir/config.json" ] && resume="--resume"
  echo "$(date +%T) $v seed $s"
  $PY -m hero_sumo.train scenarios/merge.sumocfg --algo hero --seed "$s" \
      --skills results/merge/skills/set-$((s % 3))/skills.pt --run-dir "$dir" ${FLAGS[$v]} $resume --no-progress \
      > "/tmp/ablation-$v-$s.log" 2>&1 || echo "$(date +%T) FAILED $v seed $s (see /tmp/ablation-$v-$s.log)"
done
echo "$(date +%T) done"
