#!/usr/bin/env bash
# Fig. 3: DreamHIQL's novelty target A_plus in APLUS (default 0.1, 0.2, ..., 1.0; A_minus 0), warm-up on,
# all of D_low. The paper: antmaze-teleport; at SCALE=cpu the PointMaze teleport maze is the default stand-in.
# A_plus = 0.5 is DreamHIQL's default, i.e. Table 1's run (group=table1: trained once).
# Environment: APLUS, SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh). E.g.
#   SCALE=cpu TASKS=antmaze-teleport APLUS="0.1 0.25 0.5 0.75 1.0" bash scripts/sweeps/fig3.sh
# Then: python -m tools.aggregate exp/fig3_paper exp/table1_paper --out_dir=results/fig3_paper --table=fig3
. "$(dirname "$0")/common.sh"
cells=()
for a in ${APLUS:-0.1 0.2 0.3 0.4 0.5 0.6 0.7 0.8 0.9 1.0}; do
  if [ "$a" = 0.5 ]; then
    cells+=(--cell="group=table1 dream_hiql --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}")
  else
    cells+=(--cell="aplus$a --agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy} --agent.a_plus=$a")
  fi
done
sweep --experiment=fig3 --paper_tasks=antmaze-teleport-navigate-v0 --cpu_tasks=pointmaze-teleport-navigate-v0 \
  "${cells[@]}"
