#!/usr/bin/env bash
# Where DreamHIQL's gain goes at length (results/cpu/README.md, "Longer training"): the 19 cells beside the
# 12 of HIQL and DreamHIQL at seeds 0-2 on antmaze-large and antmaze-teleport, in two lanes of one cell at a
# time (one core each), both resumable (UNFINISHED=resume), then antmaze-medium two at a time:
#   lane 1: antmaze-teleport novelty_const0 seeds 0 1 2, then mix_advantage seeds 0 1 2
#   lane 2: antmaze-teleport hiql and dream_hiql seeds 3 4, then aplus0.1 seeds 0 1 2
#   then:   antmaze-medium hiql and dream_hiql seeds 0 1 2
# A finished cell is skipped, so the script can be rerun after a stop. SAVE_DIR as in common.sh; the lanes'
# own output goes to $SAVE_DIR/long_cpu_long/_logs/lane{1,2,3}.log.
set -euo pipefail
cd "$(dirname "$0")/../.."
export SAVE_DIR=${SAVE_DIR:-exp} UNFINISHED=${UNFINISHED:-resume} ACTIVE_GRACE_S=${ACTIVE_GRACE_S:-0}
logs="$SAVE_DIR/long_cpu_long/_logs"
mkdir -p "$logs"
long() { WORKERS=1 TASKS=$1 VARIANTS=$2 SEEDS=$3 bash scripts/sweeps/long.sh; }
tele=antmaze-teleport-navigate-v0
{ long $tele novelty_const0 "0 1 2"; long $tele mix_advantage "0 1 2"; } >> "$logs/lane1.log" 2>&1 & lane1=$!
{ long $tele "hiql dream_hiql" "3 4"; long $tele aplus0.1 "0 1 2"; } >> "$logs/lane2.log" 2>&1 & lane2=$!
status=0
wait $lane1 || status=1
wait $lane2 || status=1
WORKERS=2 TASKS=antmaze-medium-navigate-v0 VARIANTS="hiql dream_hiql" SEEDS="0 1 2" bash scripts/sweeps/long.sh \
  >> "$logs/lane3.log" 2>&1 || status=1
exit $status
