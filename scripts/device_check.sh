#!/usr/bin/env bash
# The prepared check for a GPU machine (bench/device_check.py): paper-scale speed of HIQL and
# DreamHIQL and a short paper-scale training run of each, about 8 minutes on an H100, report in $OUT
# (or --out_dir). On a machine without network, the packages the image lacks (mujoco, ogbench,
# ml-collections, gymnasium) travel as wheels in .whl/ (made here by scripts/device_wheels.sh) and
# are installed into a private folder when their import fails. bench/README.md has the whole recipe.
#   bash scripts/device_check.sh                  # on the GPU machine
#   bash scripts/device_check.sh --smoke          # tiny sizes, on CPU, a few minutes (a test runs this)
# PYTHON overrides the interpreter (default: .venv/bin/python if present, else python3).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${PYTHON:-}" ]; then
  if [ -x .venv/bin/python ]; then PYTHON=.venv/bin/python; else PYTHON=python3; fi
fi
# what the check runs needs: the packages, and a PointMaze environment that builds and steps
NEEDED="import jax, flax, optax, absl, tqdm, matplotlib, ml_collections
from envs.env_utils import make_env
env = make_env('pointmaze-medium-v0'); env.reset(seed=0); env.step(env.action_space.sample())"
if ! "$PYTHON" -c "$NEEDED" 2>/dev/null; then
  WHEELS=${WHEEL_DIR:-.whl}
  if ! ls "$WHEELS"/*.whl >/dev/null 2>&1; then
    echo "error: $PYTHON cannot import the project's packages and no wheels are in $WHEELS/; on a machine with" \
      "network run 'bash scripts/device_wheels.sh' (or pip install -r requirements.txt) first." >&2
    exit 2
  fi
  SITE=${DEVICE_SITE:-/tmp/dreamhiql_site}
  echo "installing $(ls "$WHEELS"/*.whl | wc -l) carried wheels from $WHEELS into $SITE"
  "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$SITE" "$WHEELS"/*.whl
  export PYTHONPATH="$SITE${PYTHONPATH:+:$PYTHONPATH}"
  "$PYTHON" -c "$NEEDED" || { echo "error: the packages still do not import after installing $WHEELS/ (see above)." >&2; exit 2; }
fi
export PYTHONUNBUFFERED=1
exec "$PYTHON" bench/device_check.py "$@"
