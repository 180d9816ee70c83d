#!/usr/bin/env bash
# The failure timing's traced re-runs (docs/VERDICT.md, "Failure timing"): every command that
# `python -m netsim.analysis.paper.verdict timing RUNS` prints whose output is not there yet, one after the other.
# Each re-runs one arm's multi-failure episodes of one finished point with the plant trace on, and refuses
# if they re-run to other numbers than the point's. Re-running skips the finished ones.
# A refused re-run is reported and skipped, and the script exits 1 at the end.
# Usage: docs/verdict/timing.sh [REGEX]  (only the commands whose point matches REGEX, e.g. 'n15-sep0-(ideal|air)')
# Env: RUNS (runs/verdict/eval), PYTHON (.venv/bin/python). The cadic_dchi rows of the backhaul-10ms points
# re-run only with the code the evaluation ran (docs/VERDICT.md, "Deviations": a checkout of 72baf1c).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/verdict/eval}
PYTHON=${PYTHON:-.venv/bin/python}
FILTER=${1:-}
mapfile -t ALL < <("$PYTHON" -m netsim.analysis.paper.verdict timing "$RUNS")
refused=0
for cmd in "${ALL[@]}"; do
  args=${cmd#python -m netsim.studies.rerun }
  point=${args%% *}
  [[ -z "$FILTER" || "$point" =~ $FILTER ]] || continue
  out=${cmd##*--out }; out=${out%% *}
  if [ -f "$out/plant_trace.parquet" ]; then echo "$out: done"; continue; fi
  echo "$(date -u +%FT%TZ) $out: running"
  # shellcheck disable=SC2086
  if ! "$PYTHON" -m netsim.studies.rerun $args; then
    echo "$out: refused (see above)"
    refused=1
  fi
done
exit $refused
