#!/usr/bin/env bash
# Table 2: DreamHIQL with warm-up (default: one pass over D_high) and without (--agent.warmup_steps=0),
# with SIZES transitions of D_low (--suboptimal_transitions, whole episodes, the same subset for every
# seed: --suboptimal_seed 0) and with all of D_low (1M transitions: the with-warm-up cell is Table 1's
# DreamHIQL run, group=table1, trained once), plus one row with a warm-up of LONG_WARMUP x the updates on
# all of D_low (at this project's CPU preset one pass over D_high is about 8 % of training, at the paper's 0.1 %).
# The paper: antmaze-teleport; at SCALE=cpu the PointMaze teleport maze is the default stand-in.
# Environment: SIZES ("100000 200000 ... 900000"), LONG_WARMUP (0.25; empty: no such row), SEEDS, TASKS,
#   SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh). E.g. the CPU ablation on antmaze-teleport:
#   SCALE=cpu TASKS=antmaze-teleport SIZES="100000 500000" bash scripts/sweeps/table2.sh
# Then: python -m tools.aggregate exp/table2_paper exp/table1_paper --out_dir=results/table2_paper --table=table2
. "$(dirname "$0")/common.sh"
SIZES=${SIZES:-$(seq -s ' ' 100000 100000 900000)}
LONG_WARMUP=${LONG_WARMUP-0.25}
dream="--agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
cells=()
for n in $SIZES; do
  cells+=(--cell="warmup_n$n $dream --suboptimal_transitions=$n")
  cells+=(--cell="nowarmup_n$n $dream --suboptimal_transitions=$n --agent.warmup_steps=0")
done
cells+=(--cell="group=table1 dream_hiql $dream" --cell="nowarmup_all $dream --agent.warmup_steps=0")
if [ -n "$LONG_WARMUP" ]; then
  # LONG_WARMUP x the updates of a run at this scale: the CPU preset's, or main.py's default (1M)
  warm=$("$PYTHON" -c 'import sys; from utils.presets import PRESETS
steps = PRESETS["cpu"]["run"]["train_steps"] if sys.argv[2] == "cpu" else 1_000_000
print(round(float(sys.argv[1]) * steps))' "$LONG_WARMUP" "${SCALE:-paper}")
  cells+=(--cell="warmup${LONG_WARMUP}x_all $dream --agent.warmup_steps=$warm")
fi
sweep --experiment=table2 --paper_tasks=antmaze-teleport-navigate-v0 --cpu_tasks=pointmaze-teleport-navigate-v0 \
  "${cells[@]}"
