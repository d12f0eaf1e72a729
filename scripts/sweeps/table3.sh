#!/usr/bin/env bash
# Table 3: HIQL on D_high + D_low merged into one dataset ("Baseline (HIQL)"), HIQL on D_high only
# ("Ablations (All expert data)") and DreamHIQL ("Ours"), on the tasks of Table 1. The last two are
# the same runs as Table 1's (group=table1: trained once, skipped here when finished).
# Environment: SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh).
# Then: python -m tools.aggregate exp/table1_paper exp/table3_paper --out_dir=results/table3_paper --table=table3
. "$(dirname "$0")/common.sh"
sweep --experiment=table3 --paper_tasks="$PAPER_TASKS" --cpu_tasks="$CPU_TASKS" \
  --cell="hiql_merged --agent=agents/hiql.py --suboptimal_dataset_name={noisy}" \
  --cell="group=table1 hiql --agent=agents/hiql.py" \
  --cell="group=table1 dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
