#!/usr/bin/env bash
# Every dataset of the paper, one command each (rendered by `python data_gen/paper_datasets.py`; edit that
# file, not this one). Run groups by name from the repo root, e.g.
#   bash data_gen/commands.sh point            # PointMaze: no expert needed, ~1.5 min per file on one core
#   bash data_gen/commands.sh expert_ant ant   # train the ant expert (~1-2 h on 2 cores), then AntMaze
# Groups: expert_ant, expert_humanoid, point, ant, humanoid. The humanoid expert needs 40M env steps
# (10M updates of a 1024-wide critic): GPU work, about two weeks of CPU time (see data_gen/README.md).
# PY overrides the interpreter (default .venv/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}

expert_ant() {
  $PY data_gen/train_expert.py --env_name=online-ant-xy-v0 --train_steps=400000 --train_interval=1 --eval_interval=100000 --eval_episodes=50 --save_interval=400000 --save_dir=experts/ant
}

expert_humanoid() {
  $PY data_gen/train_expert.py --env_name=online-humanoid-xy-v0 --train_steps=40000000 --train_interval=4 --eval_interval=500000 --eval_episodes=50 --save_interval=40000000 --checkpoint_interval=500000 --agent.value_hidden_dims="(1024, 1024, 1024)" --agent.layer_norm=True --agent.min_q=False --save_dir=experts/humanoid
}

point() {
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate --noise=0.5 --num_episodes=1000 --max_episode_steps=1001 --seed=0 --save_path=~/.ogbench/data/pointmaze-medium-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-medium-v0 --dataset_type=navigate --noise=30 --num_episodes=1000 --max_episode_steps=1001 --seed=1 --save_path=~/.ogbench/data/pointmaze-medium-navigate_noise30-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-large-v0 --dataset_type=navigate --noise=0.5 --num_episodes=1000 --max_episode_steps=1001 --seed=2 --save_path=~/.ogbench/data/pointmaze-large-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-large-v0 --dataset_type=navigate --noise=30 --num_episodes=1000 --max_episode_steps=1001 --seed=3 --save_path=~/.ogbench/data/pointmaze-large-navigate_noise30-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-giant-v0 --dataset_type=navigate --noise=0.5 --num_episodes=500 --max_episode_steps=2001 --seed=4 --save_path=~/.ogbench/data/pointmaze-giant-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-giant-v0 --dataset_type=navigate --noise=30 --num_episodes=500 --max_episode_steps=2001 --seed=5 --save_path=~/.ogbench/data/pointmaze-giant-navigate_noise30-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-teleport-v0 --dataset_type=navigate --noise=0.5 --num_episodes=1000 --max_episode_steps=1001 --seed=6 --save_path=~/.ogbench/data/pointmaze-teleport-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=pointmaze-teleport-v0 --dataset_type=navigate --noise=30 --num_episodes=1000 --max_episode_steps=1001 --seed=7 --save_path=~/.ogbench/data/pointmaze-teleport-navigate_noise30-v0.npz
}

ant() {
  $PY data_gen/generate_locomaze.py --env_name=antmaze-medium-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=8 --save_path=~/.ogbench/data/antmaze-medium-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-medium-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=9 --save_path=~/.ogbench/data/antmaze-medium-navigate_noise2-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-large-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=10 --save_path=~/.ogbench/data/antmaze-large-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-large-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=11 --save_path=~/.ogbench/data/antmaze-large-navigate_noise2-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-giant-v0 --dataset_type=navigate --noise=0.2 --num_episodes=500 --max_episode_steps=2001 --restore_path=experts/ant --restore_epoch=400000 --seed=12 --save_path=~/.ogbench/data/antmaze-giant-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-giant-v0 --dataset_type=navigate --noise=2 --num_episodes=500 --max_episode_steps=2001 --restore_path=experts/ant --restore_epoch=400000 --seed=13 --save_path=~/.ogbench/data/antmaze-giant-navigate_noise2-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-teleport-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=14 --save_path=~/.ogbench/data/antmaze-teleport-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=antmaze-teleport-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=1001 --restore_path=experts/ant --restore_epoch=400000 --seed=15 --save_path=~/.ogbench/data/antmaze-teleport-navigate_noise2-v0.npz
}

humanoid() {
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-medium-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=2001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=16 --save_path=~/.ogbench/data/humanoidmaze-medium-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-medium-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=2001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=17 --save_path=~/.ogbench/data/humanoidmaze-medium-navigate_noise2-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-large-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=2001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=18 --save_path=~/.ogbench/data/humanoidmaze-large-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-large-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=2001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=19 --save_path=~/.ogbench/data/humanoidmaze-large-navigate_noise2-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-giant-v0 --dataset_type=navigate --noise=0.2 --num_episodes=1000 --max_episode_steps=4001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=20 --save_path=~/.ogbench/data/humanoidmaze-giant-navigate-v0.npz
  $PY data_gen/generate_locomaze.py --env_name=humanoidmaze-giant-v0 --dataset_type=navigate --noise=2 --num_episodes=1000 --max_episode_steps=4001 --restore_path=experts/humanoid --restore_epoch=40000000 --seed=21 --save_path=~/.ogbench/data/humanoidmaze-giant-navigate_noise2-v0.npz
}

if [ $# -eq 0 ]; then
  echo "usage: bash data_gen/commands.sh GROUP... (groups: expert_ant expert_humanoid point ant humanoid)" >&2
  exit 2
fi
for group in "$@"; do
  case "$group" in
    expert_ant|expert_humanoid|point|ant|humanoid) "$group" ;;
    *) echo "unknown group: $group (groups: expert_ant expert_humanoid point ant humanoid)" >&2; exit 2 ;;
  esac
done
