#!/usr/bin/env bash
# Table 1: every agent on every task. GCBC, GCIVL, GCIQL, QRL, CRL and HIQL train on the near-expert
# D_high (OGBench's benchmark column); DreamHIQL on D_high + all of the noisy D_low of the same maze.
# OGBench's per-task overrides (alpha, discount, subgoal_steps) are added by tools/cells.py.
# Environment: SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh).
#   DRY_RUN=1 scripts/sweeps/table1.sh                  print the 8 tasks x 7 agents x 8 seeds commands
#   SCALE=cpu SHARD=0/2 scripts/sweeps/table1.sh        half of the CPU-scale cells
# Then: python -m tools.aggregate exp/table1_paper --out_dir=results/table1_paper --table=table1,curves
. "$(dirname "$0")/common.sh"
sweep --experiment=table1 --paper_tasks="$PAPER_TASKS" --cpu_tasks="$CPU_TASKS" \
  --cell="gcbc --agent=agents/gcbc.py" \
  --cell="gcivl --agent=agents/gcivl.py" \
  --cell="gciql --agent=agents/gciql.py" \
  --cell="qrl --agent=agents/qrl.py" \
  --cell="crl --agent=agents/crl.py" \
  --cell="hiql --agent=agents/hiql.py" \
  --cell="dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
