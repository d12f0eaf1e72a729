#!/usr/bin/env bash
# The benchmark commands of the paper's tables, one line per (agent, task) cell, in the style of
# OGBench's impls/hyperparameters.sh. Per-task overrides are OGBench's (OGBench's
# impls/hyperparameters.sh):
#   * every command evaluates with --eval_episodes=50 (added by `run` below);
#   * alpha per agent and body (GCBC never gets overrides);
#   * --agent.discount=0.995 on giant mazes and on all humanoid mazes (every agent except GCBC;
#     a no-op for QRL, which does not use the discount);
#   * HIQL and DreamHIQL use --agent.subgoal_steps=100 on humanoid mazes;
#   * DreamHIQL takes HIQL's overrides plus the noisy dataset D_low of the same maze
#     (noise 2 for ant and humanoid, noise 30 for point).
#
# Usage:
#   scripts/hyperparameters.sh [SEEDS]          e.g. scripts/hyperparameters.sh "0 1 2"
#   SEEDS="0 1 2" scripts/hyperparameters.sh    (the first argument wins over the variable)
#   DRY_RUN=1 scripts/hyperparameters.sh         print the commands instead of running them
#   SCALE=cpu scripts/hyperparameters.sh         append --preset=cpu (utils/presets.py) to every command
#   PYTHON=.venv/bin/python scripts/hyperparameters.sh   the interpreter to use (default: python)
# Commands run one after another from the repository root.
set -euo pipefail

SEEDS="${1:-${SEEDS:-0}}"
DRY_RUN="${DRY_RUN:-0}"
SCALE="${SCALE:-paper}"
PYTHON="${PYTHON:-python}"
cd "$(dirname "$0")/.."

case "$SCALE" in
  paper) SCALE_FLAGS=() ;;
  cpu) SCALE_FLAGS=(--preset=cpu) ;;
  *) echo "error: SCALE must be 'paper' or 'cpu' (got '$SCALE')" >&2; exit 2 ;;
esac

run() {  # run ARGS...: one benchmark command for the current $seed
  local cmd=("$PYTHON" main.py "$@" --eval_episodes=50 --seed="$seed" "${SCALE_FLAGS[@]}")
  if [ "$DRY_RUN" = "1" ]; then
    echo "${cmd[*]}"
  else
    "${cmd[@]}"
  fi
}

for seed in $SEEDS; do

# pointmaze-teleport-navigate-v0
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/gcbc.py
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.003
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.0003
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/crl.py --agent.alpha=0.03
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0
run --env_name=pointmaze-teleport-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --suboptimal_dataset_name=pointmaze-teleport-navigate_noise30-v0

# antmaze-medium-navigate-v0
run --env_name=antmaze-medium-navigate-v0 --agent=agents/gcbc.py
run --env_name=antmaze-medium-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0
run --env_name=antmaze-medium-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.3
run --env_name=antmaze-medium-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.003
run --env_name=antmaze-medium-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1
run --env_name=antmaze-medium-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0
run --env_name=antmaze-medium-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --suboptimal_dataset_name=antmaze-medium-navigate_noise2-v0

# antmaze-large-navigate-v0
run --env_name=antmaze-large-navigate-v0 --agent=agents/gcbc.py
run --env_name=antmaze-large-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0
run --env_name=antmaze-large-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.3
run --env_name=antmaze-large-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.003
run --env_name=antmaze-large-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1
run --env_name=antmaze-large-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0
run --env_name=antmaze-large-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --suboptimal_dataset_name=antmaze-large-navigate_noise2-v0

# antmaze-giant-navigate-v0
run --env_name=antmaze-giant-navigate-v0 --agent=agents/gcbc.py
run --env_name=antmaze-giant-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0 --agent.discount=0.995
run --env_name=antmaze-giant-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.3 --agent.discount=0.995
run --env_name=antmaze-giant-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.003 --agent.discount=0.995
run --env_name=antmaze-giant-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=antmaze-giant-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995
run --env_name=antmaze-giant-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --suboptimal_dataset_name=antmaze-giant-navigate_noise2-v0

# antmaze-teleport-navigate-v0
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/gcbc.py
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.3
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.003
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0
run --env_name=antmaze-teleport-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --suboptimal_dataset_name=antmaze-teleport-navigate_noise2-v0

# humanoidmaze-medium-navigate-v0
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/gcbc.py
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0 --agent.discount=0.995
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.001 --agent.discount=0.995
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100
run --env_name=humanoidmaze-medium-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100 --suboptimal_dataset_name=humanoidmaze-medium-navigate_noise2-v0

# humanoidmaze-large-navigate-v0
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/gcbc.py
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0 --agent.discount=0.995
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.001 --agent.discount=0.995
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100
run --env_name=humanoidmaze-large-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100 --suboptimal_dataset_name=humanoidmaze-large-navigate_noise2-v0

# humanoidmaze-giant-navigate-v0
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/gcbc.py
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/gcivl.py --agent.alpha=10.0 --agent.discount=0.995
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/gciql.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/qrl.py --agent.alpha=0.001 --agent.discount=0.995
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/crl.py --agent.alpha=0.1 --agent.discount=0.995
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100
run --env_name=humanoidmaze-giant-navigate-v0 --agent=agents/dream_hiql.py --agent.high_alpha=3.0 --agent.low_alpha=3.0 --agent.discount=0.995 --agent.subgoal_steps=100 --suboptimal_dataset_name=humanoidmaze-giant-navigate_noise2-v0

done
