#!/usr/bin/env bash
# Table 2: DreamHIQL with warm-up (default: one pass over D_high) and without (--agent.warmup_steps=0),
# with 100k, 200k, ..., 1M transitions of D_low (--suboptimal_transitions, whole episodes, the same
# subset for every seed: --suboptimal_seed 0). The paper: antmaze-teleport; at SCALE=cpu the
# PointMaze teleport maze stands in for it.
# Environment: SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh).
# Then: python -m tools.aggregate exp/table2_paper --out_dir=results/table2_paper --table=table2
. "$(dirname "$0")/common.sh"
cells=()
for n in $(seq 100000 100000 1000000); do
  cells+=(--cell="warmup_n$n --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy} --suboptimal_transitions=$n")
  cells+=(--cell="nowarmup_n$n --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy} --suboptimal_transitions=$n --agent.warmup_steps=0")
done
sweep --experiment=table2 --paper_tasks=antmaze-teleport-navigate-v0 --cpu_tasks=pointmaze-teleport-navigate-v0 \
  "${cells[@]}"
