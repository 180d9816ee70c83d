#!/usr/bin/env bash
# The pre-registered float32-against-float64 measurement of docs/MODEL.md §4.5.1 (issue #25 item 2):
# both profiles' N = 15 scenario at channel.dtype float32 and float64 on the same 2 000 episodes of seed 7300,
# then the paired contrast table per profile into docs/float32/. Re-running resumes (netsim sweep).
# Env: RUNS (runs/float32), NETSIM (.venv/bin/netsim), WORKERS (1).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/float32}
NETSIM=${NETSIM:-.venv/bin/netsim}
WORKERS=${WORKERS:-1}
for profile in paper authors; do
  echo "$(date -u +%FT%TZ) $profile: $(git rev-parse HEAD)"
  "$NETSIM" sweep "scenarios/$profile-n15.yaml" --grid channel.dtype=float32,float64 --episodes 2000 --seed 7300 \
    --out "$RUNS/$profile" --workers "$WORKERS" --quiet
  "$NETSIM" compare "$RUNS/$profile/channel.dtype=float32" "$RUNS/$profile/channel.dtype=float64" \
    --out "docs/float32/$profile.csv" > "docs/float32/$profile.md"
  "$NETSIM" compare "$RUNS/$profile/channel.dtype=float32" "$RUNS/$profile/channel.dtype=float64" \
    --confidence 0.996875 --out "docs/float32/$profile-bonferroni.csv" > "docs/float32/$profile-bonferroni.md"
done
