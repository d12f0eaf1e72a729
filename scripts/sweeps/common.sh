# Sourced by every script in scripts/sweeps/: go to the repository root, pick the interpreter and
# hand the experiment's cells to the one runner, tools/sweep.py (SHARD, skip-finished, DRY_RUN,
# worker pool, Ray), which takes cell enumeration, OGBench's per-task overrides and scale flags from
# tools/cells.py.
#
# Environment (all optional; `python -m tools.sweep --help` has the details):
#   SEEDS="0 1 2"        seeds (default: 8 seeds 0..7 at SCALE=paper, as the paper; 0 1 2 at SCALE=cpu)
#   TASKS="antmaze-large-navigate-v0 ..."   tasks (default: the script's list for the scale;
#                        the shorthand antmaze-large means antmaze-large-navigate-v0)
#   SCALE=paper|cpu      paper: the paper's settings, 1M updates, --eval_episodes=50 (GPU work);
#                        cpu: --preset=cpu (batch 256, 2x256 MLPs, 50k updates, 50 episodes per task)
#   VARIANTS="hiql"      only these of the script's variants (by the name that starts each --cell), e.g.
#                        VARIANTS=hiql TASKS=antmaze-giant SEEDS=0 scripts/sweeps/table1.sh
#   SHARD=i/n            run only cells i, i+n, i+2n, ... (0 <= i < n), e.g. one shard per machine
#   DRY_RUN=1            print the commands (finished cells as '# skip' comments), run nothing
#   WORKERS=N            N cells at a time on this machine (default 1)
#   RAY_ADDRESS=ADDR     one Ray task per cell on that cluster ('local' starts one; pip install -r requirements-sweeps.txt)
#   UNFINISHED=resume    continue an unfinished cell with main.py --resume (default: restart it with --overwrite)
#   ACTIVE_GRACE_S=600   an unfinished cell whose files changed this recently is taken to run elsewhere and
#                        skipped; 0 after a crash, when nothing else runs, to pick it up at once
#   SAVE_DIR=exp         root of the run directories (relative paths are relative to the repository root)
#   EXTRA_ARGS="--dataset_dir=data"   appended to every main.py command
#   PYTHON=.venv/bin/python            interpreter (default: .venv/bin/python if present, else python3)
# Run directories: $SAVE_DIR/<experiment>_<scale>/<task>__<variant>__sd<seed>/ (logs in .../_logs/).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
if [ -z "${PYTHON:-}" ]; then
  if [ -x .venv/bin/python ]; then PYTHON=.venv/bin/python; else PYTHON=python3; fi
fi
export PYTHON

# The eight tasks of the paper's Tables 1 and 3 (all navigate datasets).
PAPER_TASKS="humanoidmaze-medium-navigate-v0 humanoidmaze-large-navigate-v0 humanoidmaze-giant-navigate-v0
pointmaze-teleport-navigate-v0 antmaze-medium-navigate-v0 antmaze-large-navigate-v0 antmaze-giant-navigate-v0
antmaze-teleport-navigate-v0"
# What the CPU preset can train in reasonable time: the PointMaze tasks and antmaze-medium.
CPU_TASKS="pointmaze-medium-navigate-v0 pointmaze-large-navigate-v0 pointmaze-giant-navigate-v0
pointmaze-teleport-navigate-v0 antmaze-medium-navigate-v0"

sweep() {  # sweep --experiment=NAME [--paper_tasks=...] [--cpu_tasks=...] --cell="VARIANT ARGS..." ...
  exec "$PYTHON" -m tools.sweep "$@"
}
