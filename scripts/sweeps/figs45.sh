#!/usr/bin/env bash
# Figs. 4-5: improvement of DreamHIQL over HIQL on D_high only vs maze size (free cells: medium 26,
# large 46, giant 86, teleport 45). Both are Table 1's runs (group=table1: trained once).
# The paper: AntMaze (Fig. 4) and HumanoidMaze (Fig. 5); at SCALE=cpu: PointMaze and antmaze-medium.
# Environment: SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh).
# Then: python -m tools.aggregate exp/table1_paper --out_dir=results/figs45_paper --table=figs45
. "$(dirname "$0")/common.sh"
sweep --experiment=figs45 \
  --paper_tasks="antmaze-medium-navigate-v0 antmaze-large-navigate-v0 antmaze-giant-navigate-v0 antmaze-teleport-navigate-v0 humanoidmaze-medium-navigate-v0 humanoidmaze-large-navigate-v0 humanoidmaze-giant-navigate-v0" \
  --cpu_tasks="$CPU_TASKS" \
  --cell="group=table1 hiql --agent=agents/hiql.py" \
  --cell="group=table1 dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
