#!/usr/bin/env bash
# The pre-registered study of docs/DEVICES.md (issue #26 item 5): one `netsim run` per cell
# (M devices x scheduling x traffic), all arms in it, 1 000 episodes of seed 7500. Re-running skips
# finished cells and resumes an interrupted one (a finished batch is never recomputed).
# Env: RUNS (runs/devices), NETSIM (.venv/bin/netsim), WORKERS (1), PROTOCOLS (the plan's five arms;
# the addendum's: ideal,cadic_ack_rt,cadic_dchi).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/devices}
NETSIM=${NETSIM:-.venv/bin/netsim}
WORKERS=${WORKERS:-1}
PROTOCOLS=${PROTOCOLS:-ideal,sisa,cadic,cadic_pred_rt,pair_guard}
CELLS=(
  "1 minislot periodic" "1 minislot event"
  "2 minislot periodic" "2 minislot event" "2 subband periodic" "2 subband event"
  "3 subband periodic" "3 subband event"
  "4 minislot periodic" "4 minislot event"
)
mkdir -p "$RUNS"
for cell in "${CELLS[@]}"; do
  read -r M scheduling trigger <<< "$cell"
  name="m$M-$scheduling-$trigger"
  [ "$M" = 1 ] && name="m1-$trigger"
  printf '%s\t%s\t%s\n' "$(date -u +%FT%TZ)" "$name" "$(git rev-parse HEAD)" >> "$RUNS/commits.tsv"
  "$NETSIM" run scenarios/paper-n15.yaml \
    --plugin netsim/protocols/variants/cadic_variants.py --plugin netsim/protocols/variants/verdict_arms.py \
    --set-file docs/verdict/tuned-paper.yaml --protocols "$PROTOCOLS" \
    --episodes 1000 --seed 7500 --set signalling.transport=ideal \
    --set deployment.devices_per_subnet="$M" --set radio.device_scheduling="$scheduling" --set control.trigger="$trigger" \
    --out "$RUNS/$name" --workers "$WORKERS" --quiet --no-figures
done
