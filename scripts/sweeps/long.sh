#!/usr/bin/env bash
# Longer training at CPU scale, --preset=cpu_long (the CPU preset's batch and networks, 250k updates, an
# evaluation of 5 tasks x 50 episodes every 25k, rolling checkpoints). Variants:
#   hiql            HIQL on D_high
#   dream_hiql      DreamHIQL, defaults (D_high + all of the noisy D_low)
#   novelty_const0  DreamHIQL with R = 0 everywhere (V_mix = V_exploit): the reduction to HIQL at length
#   mix_advantage   DreamHIQL mixing the advantages with R(s_t), without Eq. 18's cross term
#   aplus0.1        DreamHIQL with A_plus = 0.1 (the low end of the paper's Fig. 3)
# Default: all five on antmaze-large and antmaze-teleport, seeds 0 1 2, seed-major. The committed cells
# (results/cpu/runs/long_cpu_long/) are a subset chosen with the environment; scripts/sweeps/long_mechanism.sh
# runs the mechanism study's.
# OGBench's per-task overrides come from tools/cells.py.
# Environment: SEEDS, TASKS, VARIANTS, SHARD, DRY_RUN, WORKERS, UNFINISHED, SAVE_DIR (see common.sh).
#   DRY_RUN=1 scripts/sweeps/long.sh                     print the commands
#   WORKERS=2 UNFINISHED=resume VARIANTS="hiql dream_hiql" scripts/sweeps/long.sh   the first 12 committed cells
# Then: python -m tools.aggregate exp/long_cpu_long --out_dir=results/cpu --table=long
. "$(dirname "$0")/common.sh"
export SCALE=${SCALE:-cpu_long}
dream="--agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
sweep --experiment=long --cpu_tasks="antmaze-large-navigate-v0 antmaze-teleport-navigate-v0" \
  --cell="hiql --agent=agents/hiql.py" \
  --cell="dream_hiql $dream" \
  --cell="novelty_const0 $dream --agent.novelty=constant --agent.novelty_constant=0" \
  --cell="mix_advantage $dream --agent.mix=advantage" \
  --cell="aplus0.1 $dream --agent.a_plus=0.1"
