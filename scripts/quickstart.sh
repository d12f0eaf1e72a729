#!/usr/bin/env bash
# A small demonstration of the paper's comparison on PointMaze-medium, about 10 minutes on 2 CPU cores:
#   1. generate a small near-expert dataset D_high (noise 0.5) and a small noisy one D_low (noise 30),
#      unless they exist already;
#   2. train HIQL on D_high only, HIQL on D_high + D_low merged, and DreamHIQL (decoupled);
#   3. print their success rates side by side.
# It is a demonstration at a tiny scale (200 episodes per dataset, 10k updates, 10 episodes per task),
# not a result: see results/ for the comparison at the CPU preset and the commands behind it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
DATA=${DATA:-data/quickstart}
OUT=${OUT:-exp}
SEED=${SEED:-0}
STEPS=${STEPS:-10000}
EPISODES=${EPISODES:-200}
HIGH=pointmaze-medium-navigate-v0
LOW=pointmaze-medium-navigate_noise30-v0

mkdir -p "$DATA"
[ -f "$DATA/$HIGH.npz" ] || $PY data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 \
  --dataset_type=navigate --noise=0.5 --num_episodes="$EPISODES" --max_episode_steps=1001 --seed=0 \
  --save_path="$DATA/$HIGH.npz"
[ -f "$DATA/$LOW.npz" ] || $PY data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 \
  --dataset_type=navigate --noise=30 --num_episodes="$EPISODES" --max_episode_steps=1001 --seed=1 \
  --save_path="$DATA/$LOW.npz"

COMMON=(--env_name=$HIGH --dataset_dir="$DATA" --preset=cpu --train_steps="$STEPS" --eval_interval="$STEPS"
        --save_interval="$STEPS" --eval_episodes=10 --seed="$SEED" --save_dir="$OUT" --run_group=quickstart
        --overwrite)
$PY main.py "${COMMON[@]}" --agent=agents/hiql.py --run_name=hiql_dhigh_sd$SEED
$PY main.py "${COMMON[@]}" --agent=agents/hiql.py --run_name=hiql_merged_sd$SEED --suboptimal_dataset_name=$LOW
$PY main.py "${COMMON[@]}" --agent=agents/dream_hiql.py --run_name=dreamhiql_sd$SEED --suboptimal_dataset_name=$LOW

echo
echo "Success rates (demonstration scale; see results/ for real comparisons):"
$PY scripts/print_success.py "HIQL(D_high)=$OUT/quickstart/hiql_dhigh_sd$SEED" \
  "HIQL(merged)=$OUT/quickstart/hiql_merged_sd$SEED" "DreamHIQL=$OUT/quickstart/dreamhiql_sd$SEED"
