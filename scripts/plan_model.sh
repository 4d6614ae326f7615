#!/usr/bin/env bash
# Trains the car's planning MetaNN (models/car_plan_step) from scratch:
# a sweep dataset of the `plan_step` family, a first model, then ROUNDS
# refinement rounds (random family points seeded by the current model's
# predictions, added to the data, retrained; the final model is an
# ensemble of MEMBERS networks, default 4), then a 300-instance
# evaluation. Writes to OUT (default target/plan-model); copy the model to
# models/ by hand after reviewing the evaluation.
#
#   scripts/plan_model.sh              # 4 rounds
#   ROUNDS=2 OUT=/tmp/pm scripts/plan_model.sh
#   MEMBERS=1 INTERIOR=0 scripts/plan_model.sh   # one network, tightest certificates
#   SPEC=spec/double_integrator.yaml NAME=double_integrator_plan_step COUNT=800 REFINE=800 ROUNDS=1 MEMBERS=2 \
#     OUT=target/di-model scripts/plan_model.sh   # another spec's `plan_step` family
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -n "${REACHBC_BIN:-}" ]; then
  bin=$REACHBC_BIN
else
  cargo build --release --quiet
  bin=target/release/reachbc
fi
rounds=${ROUNDS:-4}
members=${MEMBERS:-4}
# `dataset --interior` (see scripts/experiments.sh and the README).
interior=${INTERIOR:-0.3}
out=${OUT:-target/plan-model}
mkdir -p "$out"
spec=${SPEC:-spec/car.yaml}
name=${NAME:-car_plan_step}
count=${COUNT:-1500}
refine=${REFINE:-2000}
rm -f "$out/data.jsonl"
$bin dataset $spec -p plan_step --count $count --augment 1 --interior $interior --out "$out/data.jsonl" --json > "$out/dataset.json"
$bin train $spec -p plan_step --dataset "$out/data.jsonl" --out "$out/$name" --json > "$out/train0.json"
for r in $(seq 1 "$rounds"); do
  rm -f "$out/refine$r.jsonl"
  $bin dataset $spec -p plan_step --count $refine --random --seed $((200 + r)) \
    --seed-model "$out/$name" --seed-weight 5 --interior $interior --out "$out/refine$r.jsonl" --json > "$out/refine$r.json"
  cat "$out/refine$r.jsonl" >> "$out/data.jsonl"
  m=1
  [ "$r" = "$rounds" ] && m=$members
  $bin train $spec -p plan_step --dataset "$out/data.jsonl" --out "$out/$name" --members $m --stop-on total \
    --json > "$out/train$r.json"
done
$bin evaluate $spec -p plan_step --model "$out/$name" --tests 300 --seed 1 --json | tee "$out/evaluate.json"
