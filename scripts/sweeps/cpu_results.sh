#!/usr/bin/env bash
# The CPU-preset results of results/cpu/, end to end and resumable: every step skips what is done,
# so the same command continues after a stop, on this machine or on a fresh clone.
#   data    make the datasets of TASKS that are missing, two at a time (data_gen/paper_datasets.py --missing; the
#           ant files with the committed expert), then check them against results/datasets/checksums.sha256
#   import  put the committed runs (results/cpu/runs/<group>/<run>/) into the sweep layout under
#           SAVE_DIR, so that the sweeps skip them (finished runs only; existing run dirs are left alone)
#   table3  Table 3 on TASKS: HIQL merged, and Table 1's HIQL and DreamHIQL cells
#   table1  Table 1's other agents (GCBC, GCIVL, GCIQL, QRL, CRL) on TASKS
#   fig6    Fig. 6, D_low ratio 0.25 / 0.5 / 1 on FIG_TASK
#   fig3    Fig. 3, A_plus 0.1 .. 1.0 on FIG_TASK
#   ablation  DreamHIQL's mechanism switches on ABLATION_TASKS (scripts/sweeps/ablation.sh)
#   teleport  the paper's own ablations on ANT_TASK (antmaze-teleport): Table 2 (warm-up on / off at
#           100k, 500k and all of D_low, and a warm-up of 25 % of the updates) and Fig. 3 (A_plus 0.1,
#           0.25, 0.5, 0.75, 1.0)
#   giant   antmaze-giant's first check: its two datasets, then HIQL on D_high at seed 0 alone (Table 1's
#           cell); its other cells are worth running (TASKS=antmaze-giant STEPS=table3) only if that run
#           reaches 5 % at this preset
#   long    (not in the default STEPS) antmaze-large and antmaze-teleport's datasets, then HIQL on D_high and
#           DreamHIQL at --preset=cpu_long (250k updates), seeds 0-2 (scripts/sweeps/long.sh): 3-5 h a cell
#   export  copy the runs' logs back into results/cpu/runs, rebuild the tables and figures there and
#           refresh README.md's synced Table 3 (tools.sync_readme)
#           (Figs. 4-5 from Table 1's HIQL and DreamHIQL runs: no runs of their own)
# Environment: STEPS (default: all of the above, in that order), SEEDS ("0 1 2"), WORKERS (2),
#   SAVE_DIR (~/dreamhiql_runs/sweeps), TASKS (pointmaze medium, large, teleport),
#   FIG_TASK (pointmaze-teleport-navigate-v0), ABLATION_TASKS (pointmaze-large antmaze-medium),
#   ANT_TASK (antmaze-teleport-navigate-v0), OUT (results/cpu), UNFINISHED (resume: a cell stopped midway continues
#   from its rolling checkpoint, bit for bit as if never stopped; overwrite: it starts again),
# Cost on a 2-core machine at WORKERS=2: a GCIVL or GCIQL cell 15-20 min, a HIQL cell 20-30 min, a
# DreamHIQL cell 35-55 min, a CRL cell about 35 min, a QRL cell about 1-1.2 h (1.5 h before the
# masked-max IQE); all steps from nothing about 30 h. Commit results/cpu after `export`.
#   nohup bash scripts/sweeps/cpu_results.sh > cpu_results.log 2>&1 &
#   STEPS=export bash scripts/sweeps/cpu_results.sh      # tables from what has finished so far
#   DRY_RUN=1 STEPS="data table3 table1 fig6 fig3" bash scripts/sweeps/cpu_results.sh   # the files and cells still to make
# A step that fails (a cell that crashed: its log is under SAVE_DIR/<group>/_logs/) is reported and
# the next step runs; the script then exits with status 1.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3
STEPS=${STEPS:-data import table3 table1 fig6 fig3 ablation teleport giant export}
export SEEDS=${SEEDS:-0 1 2} WORKERS=${WORKERS:-2} SCALE=cpu UNFINISHED=${UNFINISHED:-resume}
export SAVE_DIR=${SAVE_DIR:-$HOME/dreamhiql_runs/sweeps}
TASKS=${TASKS:-pointmaze-medium-navigate-v0 pointmaze-large-navigate-v0 pointmaze-teleport-navigate-v0}
FIG_TASK=${FIG_TASK:-pointmaze-teleport-navigate-v0}
ABLATION_TASKS=${ABLATION_TASKS:-pointmaze-large-navigate-v0 antmaze-medium-navigate-v0}
ANT_TASK=${ANT_TASK:-antmaze-teleport-navigate-v0}
OUT=${OUT:-results/cpu}  # where export writes the runs' logs, tables and figures
GROUPS_ALL="table1_cpu table3_cpu fig3_cpu fig6_cpu table2_cpu ablation_cpu long_cpu_long"

make_data() {  # each task's D_high and its D_low twin, named by the sweep's own rule
  local names
  names=$("$PY" -c 'import sys; from tools.cells import noisy_dataset, normalize_task
for t in dict.fromkeys(map(normalize_task, sys.argv[1:])): print(t, noisy_dataset(t))' "$@")
  if [ "${DRY_RUN:-0}" != 0 ]; then  # list what would be made
    "$PY" data_gen/paper_datasets.py --missing $names | sed 's/^/# make: /'
    return 0
  fi
  "$PY" data_gen/paper_datasets.py --missing $names | xargs -r -P 2 -I{} sh -c {}
  "$PY" data_gen/paper_datasets.py --verify $names  # same bytes as the committed runs' files? (warns if not)
}

data() { make_data $TASKS $FIG_TASK $ABLATION_TASKS $ANT_TASK; }

import_runs() {
  for g in $GROUPS_ALL; do
    [ -d "$OUT/runs/$g" ] && "$PY" -m tools.export_runs "$OUT/runs/$g" --to="$SAVE_DIR" --finished_only --keep_existing
  done
  return 0
}

table3() { TASKS="$TASKS" bash scripts/sweeps/table3.sh; }
table1() { TASKS="$TASKS" bash scripts/sweeps/table1.sh; }
fig6() { TASKS="$FIG_TASK" bash scripts/sweeps/fig6.sh; }
fig3() { TASKS="$FIG_TASK" bash scripts/sweeps/fig3.sh; }
ablation() { TASKS="$ABLATION_TASKS" CONSTANT_RUNS="$OUT/runs/table1_cpu" bash scripts/sweeps/ablation.sh; }
teleport() {
  local status=0
  TASKS="$ANT_TASK" SIZES="100000 500000" LONG_WARMUP=0.25 bash scripts/sweeps/table2.sh || status=1
  TASKS="$ANT_TASK" APLUS="0.1 0.25 0.5 0.75 1.0" bash scripts/sweeps/fig3.sh || status=1
  return $status
}

long() {
  make_data antmaze-large-navigate-v0 antmaze-teleport-navigate-v0
  bash scripts/sweeps/long.sh
}

giant() {
  make_data antmaze-giant-navigate-v0
  TASKS=antmaze-giant-navigate-v0 SEEDS=0 VARIANTS=hiql bash scripts/sweeps/table1.sh
}

export_tables() {  # the runs' logs into OUT/runs, then every table of tools/tables.py from them
  local groups=()
  for g in $GROUPS_ALL; do [ -d "$SAVE_DIR/$g" ] && groups+=("$SAVE_DIR/$g"); done
  "$PY" -m tools.export_runs "${groups[@]}" --to="$OUT/runs" || return 1
  "$PY" -m tools.rebuild "$OUT" "$OUT/runs" || return 1
  # the README's synced blocks name results/cpu/: refresh them only when that is what was rebuilt
  if [ "$OUT" = results/cpu ]; then "$PY" -m tools.sync_readme; fi
  return 0
}

step_fn() {  # the function that runs a step, or '' for an unknown step
  case "$1" in
    data|table3|table1|fig6|fig3|ablation|teleport|giant|long) echo "$1" ;;
    import) echo import_runs ;;
    export) echo export_tables ;;
  esac
}

for step in $STEPS; do  # refuse a misspelt step before anything runs
  [ -n "$(step_fn "$step")" ] ||
    { echo "unknown step: $step (steps: data import table3 table1 fig6 fig3 ablation teleport giant long export)" >&2; exit 2; }
done
failed=0
for step in $STEPS; do
  echo "== $step ($(date -u +%H:%M:%S))"
  "$(step_fn "$step")" || { echo "== $step failed; going on with the next step" >&2; failed=1; }
done
exit $failed
