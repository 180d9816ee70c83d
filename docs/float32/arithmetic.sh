#!/usr/bin/env bash
# The pre-registered measurement of radio.arithmetic float32 (docs/MODEL.md §4.5.1, issue #25 item 2):
# the float64 arm is the channel.dtype=float32 run of docs/float32/run.sh (same 2 000 episodes of seed 7300,
# float32 gains, radio.arithmetic float64); this script adds the radio.arithmetic=float32 run per profile and
# writes the paired contrast tables. Re-running resumes. Env: RUNS (runs/float32), NETSIM, WORKERS (1).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/float32}
NETSIM=${NETSIM:-.venv/bin/netsim}
WORKERS=${WORKERS:-1}
for profile in paper authors; do
  base="$RUNS/$profile/channel.dtype=float32"
  [ -f "$base/run.json" ] || { echo "$base: run docs/float32/run.sh first" >&2; exit 2; }
  echo "$(date -u +%FT%TZ) $profile: $(git rev-parse HEAD)"
  "$NETSIM" run "scenarios/$profile-n15.yaml" --episodes 2000 --seed 7300 --set radio.arithmetic=float32 \
    --out "$RUNS/$profile/radio.arithmetic=float32" --workers "$WORKERS" --quiet --no-figures
  "$NETSIM" compare "$RUNS/$profile/radio.arithmetic=float32" "$base" \
    --out "docs/float32/arithmetic-$profile.csv" > "docs/float32/arithmetic-$profile.md"
  "$NETSIM" compare "$RUNS/$profile/radio.arithmetic=float32" "$base" \
    --confidence 0.996875 --out "docs/float32/arithmetic-$profile-bonferroni.csv" \
    > "docs/float32/arithmetic-$profile-bonferroni.md"
done
