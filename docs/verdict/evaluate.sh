#!/usr/bin/env bash
# The evaluation of docs/VERDICT.md: every point's `netsim run`, from `python -m netsim.analysis.paper.verdict commands`,
# the 9 000-episode headline points first, then the others, each in its own resumable run directory.
# Re-running skips finished points and resumes an interrupted one (a finished batch is never recomputed).
# Each start or resume of a point appends its time, point and commit to RUNS/commits.tsv.
# Usage: docs/verdict/evaluate.sh [PROFILE ...]  (default: paper authors). Env: RUNS (runs/verdict/eval),
# NETSIM (.venv/bin/netsim), PYTHON (.venv/bin/python), WORKERS (2).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/verdict/eval}
NETSIM=${NETSIM:-.venv/bin/netsim}
PYTHON=${PYTHON:-.venv/bin/python}
WORKERS=${WORKERS:-2}
PROFILES=("$@")
[ ${#PROFILES[@]} -gt 0 ] || PROFILES=(paper authors)
for profile in "${PROFILES[@]}"; do  # every arm must have its validated pick (docs/verdict/assemble.py)
  if grep -q "Not tuned yet" "docs/verdict/tuned-$profile.yaml"; then
    echo "evaluate.sh: docs/verdict/tuned-$profile.yaml: $(grep -o 'Not tuned yet.*' "docs/verdict/tuned-$profile.yaml")" >&2
    exit 2
  fi
done
mapfile -t ALL < <("$PYTHON" -m netsim.analysis.paper.verdict commands "$RUNS" --tuned 'docs/verdict/tuned-{profile}.yaml')
finished() { "$PYTHON" -c "import sys; from netsim.core import results; sys.exit(not results.is_finished(sys.argv[1]))" "$1"; }
run_points() {  # $1: "headline" (the 9 000-episode points) or "other"
  for cmd in "${ALL[@]}"; do
    case "$cmd" in *"--episodes 9000 "*) kind=headline ;; *) kind=other ;; esac
    [ "$kind" = "$1" ] || continue
    for profile in "${PROFILES[@]}"; do
      case "$cmd" in *"scenarios/$profile-n"*) ;; *) continue ;; esac
      out=${cmd##*--out }; out=${out%% *}
      if finished "$out"; then echo "$out: done"; continue; fi
      echo "$(date -u +%FT%TZ) $out: running"
      printf '%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$(basename "$out")" "$(git rev-parse HEAD)" >> "$RUNS/commits.tsv"
      # shellcheck disable=SC2086
      "$NETSIM" ${cmd#netsim } --workers "$WORKERS" --quiet --no-figures
    done
  done
}
run_points headline
run_points other
