#!/usr/bin/env bash
# The tunings of docs/VERDICT.md ("Tuning, identical for every arm"): each arm once per profile at
# N = 15, ideal signalling, no minimum separation; 400 trials x 20 episodes of seed 6101, objectives
# failed, mean, max; the Pareto set validated on 200 episodes of seed 6102. Resumable: re-running
# skips finished studies and resumes an interrupted one. Usage: docs/verdict/tune.sh [ARM ...]
# (default: the three CADIC arms). sisa_pc is tuned as sisa_pc_rt, SISA+PC under its own section
# (netsim/protocols/variants/verdict_arms.py), so that its picks land in protocol.sisa_pc_rt, not SISA's protocol.sisa.
set -euo pipefail
cd "$(dirname "$0")/../.."
NETSIM=${NETSIM:-.venv/bin/netsim}
OUT=${OUT:-runs/verdict/tune}
WORKERS=${WORKERS:-1}
COMMON=(--trials 400 --episodes 20 --objectives failed,mean,max --seed 6101 --set seed=6101
        --validate 200 --validate-seed 6102 --workers "$WORKERS" --quiet)
declare -A ARM_ARGS=(
  [cadic_true]="--protocol cadic --set protocol.cadic.chi=true"
  [cadic_predicted]="--protocol cadic --set protocol.cadic.chi=predicted"
  [cadic_predicted_ack]="--protocol cadic --set protocol.cadic.chi=predicted_ack"
  [sisa]="--protocol sisa"
  [sisa_pc]="--protocol sisa_pc_rt --plugin netsim/protocols/variants/verdict_arms.py"
  [seq_greedy]="--protocol seq_greedy"
  [cadic_dchi]="--protocol cadic_dchi"
  [pair_guard]="--protocol pair_guard"
)
ARMS=("$@")
[ ${#ARMS[@]} -gt 0 ] || ARMS=(cadic_true cadic_predicted cadic_predicted_ack)
for profile in paper authors; do
  for arm in "${ARMS[@]}"; do
    dir="$OUT/$profile-$arm"
    if [ -f "$dir/validation.csv" ]; then echo "$dir: done"; continue; fi  # validated, not only tuned
    echo "$(date -u +%FT%TZ) $dir: tuning"
    # shellcheck disable=SC2086
    "$NETSIM" tune "scenarios/$profile-n15.yaml" ${ARM_ARGS[$arm]} "${COMMON[@]}" --out "$dir"
  done
done
