#!/usr/bin/env bash
# The paper's comparison at a small scale, on 2 CPU cores:
#   1. generate a near-expert dataset D_high (noise 0.5) and a noisy one D_low (noise 30) for one maze,
#      unless they exist already;
#   2. train HIQL on D_high only, HIQL on D_high + D_low merged, and DreamHIQL (decoupled), side by side;
#   3. print their success rates, then what the committed CPU-preset results (results/cpu/table3.csv)
#      say about the same maze.
# The default setting and what it showed at seeds 0-2 are in results/quickstart/README.md, with the time.
# Every setting is an environment variable: MAZE, EPISODES, STEPS, WIDTH, BATCH, EVAL_EPISODES, SEED.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
DEFAULTS="pointmaze-medium 1000 30000 128 128 20"  # the setting of the committed seeds (results/quickstart/)
read -r D_MAZE D_EPISODES D_STEPS D_WIDTH D_BATCH D_EVAL <<< "$DEFAULTS"
MAZE=${MAZE:-$D_MAZE}
EPISODES=${EPISODES:-$D_EPISODES}
STEPS=${STEPS:-$D_STEPS}
WIDTH=${WIDTH:-$D_WIDTH}
BATCH=${BATCH:-$D_BATCH}
EVAL_EPISODES=${EVAL_EPISODES:-$D_EVAL}
SEED=${SEED:-0}
DATA=${DATA:-data/quickstart/${MAZE}_ep${EPISODES}}
OUT=${OUT:-exp}
GROUP=${GROUP:-quickstart}
HIGH=$MAZE-navigate-v0
LOW=$MAZE-navigate_noise30-v0

mkdir -p "$DATA" "$OUT/$GROUP"
generate() {  # generate NOISE SEED FILE: one dataset, unless it is there
  [ -f "$DATA/$3.npz" ] || $PY data_gen/generate_locomaze.py --env_name="$MAZE-v0" --dataset_type=navigate \
    --noise="$1" --num_episodes="$EPISODES" --max_episode_steps=1001 --seed="$2" --save_path="$DATA/$3.npz" > "$DATA/$3.log" 2>&1 \
    || { echo "error: generating $3 failed; its output is in $DATA/$3.log" >&2; return 1; }
}
generate 0.5 0 "$HIGH" & high=$!
generate 30 1 "$LOW" & low=$!
wait $high && wait $low

HIDDEN="($WIDTH,$WIDTH)"
COMMON=(--env_name=$HIGH --dataset_dir="$DATA" --preset=cpu --train_steps="$STEPS" --log_interval=1000
        --eval_interval="$STEPS" --save_interval="$STEPS" --eval_episodes="$EVAL_EPISODES" --seed="$SEED"
        --save_dir="$OUT" --run_group="$GROUP" --overwrite --progress=false
        --agent.batch_size="$BATCH" --agent.actor_hidden_dims="$HIDDEN" --agent.value_hidden_dims="$HIDDEN")
run() {  # run NAME AGENT ARGS...: one arm, its output in NAME.log (--agent before its --agent.KEY overrides)
  local name=$1 agent=$2; shift 2
  $PY main.py --agent="$agent" "${COMMON[@]}" --run_name="$name" "$@" > "$OUT/$GROUP/$name.log" 2>&1 \
    || { echo "error: the $name run failed; its output is in $OUT/$GROUP/$name.log" >&2; return 1; }
}
echo "Training 3 agents on $MAZE (seed $SEED, $STEPS updates, ${WIDTH}x${WIDTH} MLPs, batch $BATCH) ..."
run hiql_dhigh_sd$SEED agents/hiql.py & pids=($!)
run hiql_merged_sd$SEED agents/hiql.py --suboptimal_dataset_name=$LOW & pids+=($!)
run dreamhiql_sd$SEED agents/dream_hiql.py --suboptimal_dataset_name=$LOW --agent.novelty_hidden_dims="$HIDDEN" & pids+=($!)
for pid in "${pids[@]}"; do wait "$pid"; done

SEEDS_FLAG=()  # the committed seeds of this setting, where it is the default one
[ "$MAZE $EPISODES $STEPS $WIDTH $BATCH $EVAL_EPISODES" = "$DEFAULTS" ] && SEEDS_FLAG=(--seeds=results/quickstart/runs)
echo
$PY scripts/print_success.py "HIQL(D_high)=$OUT/$GROUP/hiql_dhigh_sd$SEED" \
  "HIQL(merged)=$OUT/$GROUP/hiql_merged_sd$SEED" "DreamHIQL=$OUT/$GROUP/dreamhiql_sd$SEED" \
  "${SEEDS_FLAG[@]}" --committed="$HIGH"
