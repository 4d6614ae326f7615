#!/usr/bin/env bash
# Reproduces the paper's validity table: dataset -> train -> evaluate for the
# three case studies, then writes docs/experiments.md (our numbers beside the
# paper's) with loss curves and reach-set plots.
#
#   scripts/experiments.sh           # full run (2000 sweep points + 2 augmentations each, 1000 tests)
#   scripts/experiments.sh --quick   # CI-sized smoke run (results go to target/experiments-quick)
#   ROUNDS=4 scripts/experiments.sh  # more refinement rounds (default 2)
#   ONLY=linear_complex scripts/experiments.sh  # re-run one case study, keep the others' results
#   scripts/experiments.sh --report  # rewrite the table from the last run's results
#   scripts/experiments.sh --reevaluate  # re-run the final evaluations (on a quiet
#                                        # machine, for the timings), then --report
#   scripts/experiments.sh --retrain     # keep the last run's data; train the final
#                                        # models again (current settings), evaluate, report
#   MEMBERS=4 STOP_ON=total              # the final model: an ensemble of MEMBERS
#                                        # networks, early stopping on STOP_ON (the defaults)
#   WORK=DIR OUT=DIR INTERIOR_car=0.3    # try other settings apart from the committed run
#   INTERIOR_FLOW_car=0.8                # a case's `dataset --interior-flow`,
#   MIN_FLOW_MARGIN_car=0.015            # and `dataset --min-flow-margin`
#   HIDDEN_car=128,128,128               # the final model's hidden layers for one case
#   MEMBERS_car=8                        # the final ensemble's size for one case
#   scripts/experiments.sh --resume      # go on with an interrupted run: stages whose
#                                        # results are in WORK are kept, an unfinished
#                                        # dataset is resumed where it stopped
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0; report=0; reevaluate=0; retrain=0; resume=0
for arg in "$@"; do
  case $arg in
    --quick) quick=1 ;;
    --resume) resume=1 ;;
    --report) report=1 ;;
    --reevaluate) reevaluate=1; report=1 ;;
    --retrain) retrain=1 ;;
    *) echo "unknown option $arg (see the comment at the top of $0)" >&2; exit 2 ;;
  esac
done
# REACHBC_BIN: a binary to run instead of building one (a copy keeps a long
# run independent of later builds).
if [ -n "${REACHBC_BIN:-}" ]; then
  bin=$REACHBC_BIN
else
  cargo build --release --quiet
  bin=target/release/reachbc
fi
# rounds: refinement rounds after the first model (each draws `refine`
# random family points, seeds every search with the current model's
# prediction, adds those records and retrains; see the README).
if [ $quick = 1 ]; then
  count=60; augment=0; epochs=300; tests=40; out=target/experiments-quick; rounds=1; refine=40; members=${MEMBERS:-2}
else
  count=2000; augment=2; epochs=3000; tests=1000; out=docs; rounds=${ROUNDS:-2}; refine=3000; members=${MEMBERS:-4}
fi
# The final model: an ensemble (the mean of `members` networks' predictions
# is still one candidate, verified as is) with early stopping on the total
# loss; on linear_complex's 4-round data, 4 members took first-shot
# validity from 90.5% (one network) to 96.5% (see the README).
stop_on=${STOP_ON:-total}
# A quick run keeps its data apart, so it never clobbers a full run's.
# WORK and OUT move the data and the table (for trying settings without
# touching the committed results).
work=${WORK:-target/experiments-data}
[ $quick = 1 ] && work=${WORK:-target/experiments-quick-data}
out=${OUT:-$out}
mkdir -p "$work" "$out"
# Progress on stderr: each stage as it starts, with the time since the start.
started=$(date +%s)
say() { echo "[$(( $(date +%s) - started )) s] $*" >&2; }
[ $report = 1 ] || say "data and models go to $work, the table and plots to $out"
rows=()
# Per case: spec, problem, plot axes, the paper's first-shot figure, and
# the dataset's `--interior`, `--interior-flow` and `--min-flow-margin`.
# `--interior 0.3` for linear_complex raised first-shot validity in a mini
# pipeline from 76.8% to 84.5%; for the car it took the first model from
# 40.7% to 85.5% and the final one from 96.0% to 99.9%, with {B <= 0}
# covering 99.4% of Xb instead of 96.9%. `--interior-flow 0.8` took
# linear_complex from 97.5% to 98.4%, and `--min-flow-margin 0.015` with it
# to 100%, with reach sets 15% larger (see the README).
# INTERIOR_<spec>=BETA, INTERIOR_FLOW_<spec>=BETA and MIN_FLOW_MARGIN_<spec>=M
# override a case's values.
for case in "linear_real reach_hull x,y 99.3 0 0 0" "linear_complex sweep x,y 99.2 0.3 0.8 0.015" "car sweep x,y 99.5 0.3 0 0"; do
  set -- $case
  spec=$1; problem=$2; axes=$3; paper=$4; interior=$5; interior_flow=$6; min_flow_margin=$7
  override="INTERIOR_$spec"
  interior=${!override:-$interior}
  override="INTERIOR_FLOW_$spec"
  interior_flow=${!override:-$interior_flow}
  override="MIN_FLOW_MARGIN_$spec"
  min_flow_margin=${!override:-$min_flow_margin}
  # HIDDEN_<spec>=a,b,c sets the final model's hidden layers (default 64,64).
  override="HIDDEN_$spec"
  hidden=${!override:-64,64}
  override="MEMBERS_$spec"
  case_members=${!override:-$members}
  data="$work/$spec.jsonl"
  model="$work/$spec.model"
  rows+=("$spec $problem $paper")
  if [ $reevaluate = 1 ]; then
    $bin evaluate "spec/$spec.yaml" --problem "$problem" --model "$model" --tests $tests --seed 1 --json > "$work/$spec.eval.json"
  fi
  [ $report = 1 ] && continue
  [ -n "${ONLY:-}" ] && [ "$ONLY" != "$spec" ] && continue
  union="$work/$spec.union.jsonl"
  # step RESULT CMD...: runs CMD with its JSON report going to RESULT, written
  # only when CMD succeeds; with --resume, a step whose RESULT exists is kept.
  step() {
    local result=$1; shift
    if [ $resume = 1 ] && [ -f "$result" ]; then say "$spec: kept $(basename "$result") (--resume)"; return 0; fi
    "$@" > "$result.partial" && mv "$result.partial" "$result"
  }
  # The union of the first dataset and the refinement rounds up to $1, built
  # anew each time (so that a resumed run never appends a round twice).
  unite() {
    cat "$data" > "$union.partial"
    for k in $(seq 1 "$1"); do cat "$work/$spec.refine$k.jsonl" >> "$union.partial"; done
    mv "$union.partial" "$union"
  }
  final() {
    say "$spec: training the final model ($case_members networks, at most $epochs epochs)"
    step "$work/$spec.train.json" $bin train "spec/$spec.yaml" --problem "$problem" --dataset "$union" --out "$model" --epochs $epochs \
      --members $case_members --stop-on $stop_on --hidden $hidden --plot "$out/metann_${spec}_loss.png" --json
    say "$spec: evaluating on $tests fresh instances"
    step "$work/$spec.eval.json" $bin evaluate "spec/$spec.yaml" --problem "$problem" --model "$model" --tests $tests --seed 1 --json
    if [ "$spec" = car ]; then extra="--input v=6,omega=0.1"; else extra=""; fi
    step "$work/$spec.certify.json" $bin certify "spec/$spec.yaml" --problem "$problem" --model "$model" $extra --axes "$axes" --plot "$out/metann_${spec}_reach.png" --json || true
  }
  if [ $retrain = 1 ]; then
    [ -f "$union" ] || { echo "no data for $spec in $work: run the full script first" >&2; exit 2; }
    final
    continue
  fi
  if [ $resume = 0 ]; then
    # A fresh run: this case's earlier data, models and results go.
    rm -f "$data" "$union" "$work/$spec".bpk "$work/$spec".m*.bpk "$work/$spec".json "$work/$spec".*.json "$work/$spec".refine*.jsonl*
  fi
  say "$spec: dataset of $count points ($augment augmentations each)"
  # `dataset` appends to its output and resumes where an interrupted run stopped.
  step "$work/$spec.dataset.json" $bin dataset "spec/$spec.yaml" --problem "$problem" --count $count --augment $augment \
    --interior $interior --interior-flow $interior_flow --min-flow-margin $min_flow_margin --out "$data" --json
  say "$spec: training the first model"
  step "$work/$spec.train0.json" $bin train "spec/$spec.yaml" --problem "$problem" --dataset "$data" --out "$model" --epochs $epochs --json
  step "$work/$spec.eval0.json" $bin evaluate "spec/$spec.yaml" --problem "$problem" --model "$model" --tests $tests --seed 1 --json
  for r in $(seq 1 $rounds); do
    more="$work/$spec.refine$r.jsonl"
    say "$spec: refinement round $r of $rounds ($refine points seeded by the model)"
    step "$work/$spec.refine$r.json" $bin dataset "spec/$spec.yaml" --problem "$problem" --count $refine --augment $augment --random --seed $((100 + r)) \
      --seed-model "$model" --seed-weight 5 --interior $interior --interior-flow $interior_flow --min-flow-margin $min_flow_margin --out "$more" --json
    unite $r
    # Intermediate models (they seed the next round) are single networks.
    [ $r = $rounds ] || step "$work/$spec.train$r.json" $bin train "spec/$spec.yaml" --problem "$problem" --dataset "$union" --out "$model" --epochs $epochs --json
  done
  if [ $rounds = 0 ]; then unite 0; fi
  final
done
python3 - "$work" "$out" "$count" "$augment" "$epochs" "$tests" "$rounds" "${rows[@]}" <<'PY'
import json, sys, datetime
import os
work, out, count, augment, epochs, tests, rounds = sys.argv[1:8]
# The rounds the results came from (a --report run does not know them).
first = sys.argv[8].split()[0]
rounds = str(sum(1 for r in range(1, 100) if os.path.exists(f"{work}/{first}.refine{r}.json")))
def members_of(spec):
    try:
        return len(json.load(open(f"{work}/{spec}.train.json")).get("members") or [None])
    except (FileNotFoundError, ValueError):
        return 1
lines = [
    "# MetaNN experiments",
    "",
    f"Generated by `scripts/experiments.sh` on {datetime.date.today()} ({rounds} refinement rounds; sweep {count} points, {augment} augmentations each, "
    f"at most {epochs} epochs; then refinement rounds of random points seeded by the current model's predictions; "
    f"{tests} fresh random test instances, 2 s budget each, this 2-core machine). "
    f"The refined model is an ensemble (column `networks`): the mean of its networks' predictions, one candidate per instance.",
    "",
    "| problem | records | networks | first-shot valid (first model) | first-shot valid (refined) | paper | fitted variants (no search) | valid after repair (2 s) | predict+verify median ms | p99 ms | paper (extract+verify) |",
    "|---|---|---|---|---|---|---|---|---|---|---|",
]
notes = []
for row in sys.argv[8:]:
    spec, problem, paper = row.split()
    d = json.load(open(f"{work}/{spec}.dataset.json"))
    records = d['certified'] + d['augmented']
    r = 1
    while True:
        try:
            x = json.load(open(f"{work}/{spec}.refine{r}.json"))
        except FileNotFoundError:
            break
        records += x['certified'] + x['augmented']
        r += 1
    e0 = json.load(open(f"{work}/{spec}.eval0.json"))
    e = json.load(open(f"{work}/{spec}.eval.json"))
    lines.append(
        f"| {spec} / {problem} | {records} | {members_of(spec)} | {100*e0['first_shot_valid']:.1f}% | {100*e['first_shot_valid']:.1f}% | {paper}% | "
        f"{100*e['valid_without_search']:.1f}% | {100*e['valid_after_repair']:.1f}% | {e['median_ms']:.2f} | {e['p99_ms']:.2f} | < 700 |"
    )
    fails = e.get('first_shot_failures', {})
    if fails:
        notes.append(f"- {spec}: predictions not proved, by first condition not proved: " + ", ".join(f"{v} {k}" for k, v in sorted(fails.items())))
lines += [""] + notes
lines += ["", "Loss curves and reach sets (`metann_<spec>_loss.png`, `metann_<spec>_reach.png`) are beside this file.", ""]
open(f"{out}/experiments.md", "w").write("\n".join(lines))
print("\n".join(lines))
PY
say "done: the table is $out/experiments.md (plots beside it), data and models in $work"

