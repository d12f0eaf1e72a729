#!/usr/bin/env bash
# Longer training at CPU scale: HIQL on D_high and DreamHIQL (defaults: D_high + all of the noisy D_low)
# at --preset=cpu_long (the CPU preset's batch and networks, 250k updates, an evaluation of 5 tasks x 50
# episodes every 25k, rolling checkpoints) on antmaze-large and antmaze-teleport, seeds 0 1 2: 12 cells,
# seed-major (both arms of both mazes at seed 0 first). OGBench's per-task overrides come from tools/cells.py.
# Environment: SEEDS, TASKS, VARIANTS, SHARD, DRY_RUN, WORKERS, UNFINISHED, SAVE_DIR (see common.sh).
#   DRY_RUN=1 scripts/sweeps/long.sh                     print the 12 commands
#   WORKERS=2 UNFINISHED=resume scripts/sweeps/long.sh   two at a time; a stopped cell continues
# Then: python -m tools.aggregate exp/long_cpu_long --out_dir=results/cpu --table=long
. "$(dirname "$0")/common.sh"
export SCALE=${SCALE:-cpu_long}
sweep --experiment=long --cpu_tasks="antmaze-large-navigate-v0 antmaze-teleport-navigate-v0" \
  --cell="hiql --agent=agents/hiql.py" \
  --cell="dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
