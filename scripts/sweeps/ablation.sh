#!/usr/bin/env bash
# DreamHIQL's mechanism switches (agents/dream_hiql.py, docs/agents.md), one changed at a time, beside
# Table 1's DreamHIQL with the paper's settings and HIQL on D_high (group=table1: trained once):
#   mix_advantage      --agent.mix=advantage: (1 - R(s_t)) A_exploit + R(s_t) A_explore, no cross term
#   novelty_const<c>   --agent.novelty=constant, c = the learned R's mean on D_high states at the last logged
#                      step of the task's Table 1 DreamHIQL seeds CONSTANT_SEEDS ("0 1 2"), read from
#                      CONSTANT_RUNS (default: results/cpu/runs/table1_cpu at SCALE=cpu, the committed runs;
#                      $SAVE_DIR/table1_paper at SCALE=paper) by `python -m tools.mechanism ... --final=r_high`;
#                      NOVELTY_CONSTANT=c sets it for every task instead
#   novelty_const0.5   --agent.novelty=constant at 0.5 (A_plus: the value R is trained towards on D_low)
#   low_actor_both     --agent.low_actor_data=both: the low-level policy also trains on D_low transitions
#   novelty_xy         --agent.novelty_input=xy: R reads only the maze position (ant and humanoid mazes; a
#                      PointMaze observation is its position, so there it equals the default)
# Default tasks (both scales): pointmaze-large-navigate-v0 antmaze-medium-navigate-v0.
# Environment: SEEDS, TASKS, SCALE, SHARD, DRY_RUN, WORKERS, RAY_ADDRESS (see common.sh).
# Then: python -m tools.aggregate exp/ablation_cpu exp/table1_cpu --out_dir=results/cpu --table=ablation --seeds=0,1,2
. "$(dirname "$0")/common.sh"
SCALE=${SCALE:-paper}
TASKS=${TASKS:-pointmaze-large-navigate-v0 antmaze-medium-navigate-v0}
CONSTANT_SEEDS=${CONSTANT_SEEDS:-0 1 2}
if [ "$SCALE" = cpu ]; then
  CONSTANT_RUNS=${CONSTANT_RUNS:-results/cpu/runs/table1_cpu}
else
  CONSTANT_RUNS=${CONSTANT_RUNS:-${SAVE_DIR:-exp}/table1_$SCALE}
fi

learned_r_mean() {  # the task's learned R on D_high states, mean over CONSTANT_SEEDS, 3 decimals
  local task=$1 dirs=() seed
  for seed in $CONSTANT_SEEDS; do
    local d="$CONSTANT_RUNS/${task}__dream_hiql__sd$seed"
    if [ ! -f "$d/train.csv" ]; then
      echo "error: $d/train.csv is missing: novelty=constant needs Table 1's DreamHIQL seeds $CONSTANT_SEEDS on" \
        "$task (scripts/sweeps/table1.sh), or set NOVELTY_CONSTANT=c" >&2
      return 1
    fi
    dirs+=("$d")
  done
  "$PYTHON" -m tools.mechanism "${dirs[@]}" --final=r_high
}

status=0
for task in $TASKS; do
  task=$("$PYTHON" -c 'import sys; from tools.cells import normalize_task; print(normalize_task(sys.argv[1]))' "$task")
  constant=${NOVELTY_CONSTANT:-$(learned_r_mean "$task")} || exit 2
  dream="--agent=agents/dream_hiql.py --suboptimal_dataset_name={noisy}"
  cells=(--cell="group=table1 hiql --agent=agents/hiql.py"
         --cell="group=table1 dream_hiql $dream"
         --cell="mix_advantage $dream --agent.mix=advantage"
         --cell="novelty_const$constant $dream --agent.novelty=constant --agent.novelty_constant=$constant"
         --cell="novelty_const0.5 $dream --agent.novelty=constant --agent.novelty_constant=0.5"
         --cell="low_actor_both $dream --agent.low_actor_data=both")
  [ "${task%%maze-*}" = point ] || cells+=(--cell="novelty_xy $dream --agent.novelty_input=xy")
  "$PYTHON" -m tools.sweep --experiment=ablation --tasks="$task" --scale="$SCALE" "${cells[@]}" || status=1
done
exit $status
