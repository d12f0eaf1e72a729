#!/usr/bin/env bash
# Fig. 6: DreamHIQL with |D_low| = ratio x |D_high| transitions (--suboptimal_ratio, whole episodes).
#
# The ratio is limited by the size of the D_low file: OGBench-sized files (1000 episodes x 1001
# steps; giant 500 x 2001) hold as many transitions as D_high, so the standard files allow ratios
# up to 1, and a larger ratio stops the run with main.py's "dataset holds only ..." error. For
# ratios 2 and 4, generate D_low files 4x as large into a separate directory (so that Table 1's
# "all of D_low" keeps meaning the standard file) and point NOISY_DIR at it, e.g.
#   python data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate --noise=30 \
#     --num_episodes=4000 --max_episode_steps=1001 --save_path=$HOME/.ogbench/data/noisy_x4/pointmaze-medium-navigate_noise30-v0.npz
# Environment (besides SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS, see common.sh):
#   NOISY_DIR=DIR   read D_low from DIR/<noisy dataset>.npz (default: unset, the standard file by name)
#   RATIOS="..."    default "0.25 0.5 1" without NOISY_DIR, "0.25 0.5 1 2 4" with it
# The paper does not name Fig. 6's five tasks; the default here: the four AntMaze mazes and
# humanoidmaze-giant (paper scale), the four PointMaze mazes (cpu scale).
# Then: python -m tools.aggregate exp/fig6_paper exp/table1_paper --out_dir=results/fig6_paper --table=fig6
. "$(dirname "$0")/common.sh"
if [ -n "${NOISY_DIR:-}" ]; then
  low="--suboptimal_dataset_path=$NOISY_DIR/{noisy}.npz"
  RATIOS="${RATIOS:-0.25 0.5 1 2 4}"
else
  low="--suboptimal_dataset_name={noisy}"
  RATIOS="${RATIOS:-0.25 0.5 1}"
fi
cells=()
for r in $RATIOS; do
  cells+=(--cell="ratio$r --agent=agents/dream_hiql.py $low --suboptimal_ratio=$r")
done
sweep --experiment=fig6 \
  --paper_tasks="antmaze-medium-navigate-v0 antmaze-large-navigate-v0 antmaze-giant-navigate-v0 antmaze-teleport-navigate-v0 humanoidmaze-giant-navigate-v0" \
  --cpu_tasks="pointmaze-medium-navigate-v0 pointmaze-large-navigate-v0 pointmaze-giant-navigate-v0 pointmaze-teleport-navigate-v0" \
  "${cells[@]}"
