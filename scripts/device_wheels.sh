#!/usr/bin/env bash
# Download, into .whl/, the wheels that scripts/device_check.sh installs on a GPU machine without
# network whose image already holds jax (CUDA), flax, optax, absl-py, numpy, matplotlib and tqdm:
# mujoco (+ mujoco-core, glfw), ogbench, gymnasium (+ farama-notifications) and ml-collections, for
# Python 3.12 on manylinux x86-64 (about 20 MB; PY_VERSION overrides 3.12). .whl/ is git-ignored.
set -euo pipefail
cd "$(dirname "$0")/.."
PY_VERSION=${PY_VERSION:-3.12}
mkdir -p .whl
python3 -m pip download --no-deps --only-binary=:all: --python-version "$PY_VERSION" --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  --platform manylinux2014_x86_64 --platform manylinux1_x86_64 -d .whl \
  mujoco==4.1.0 mujoco-core==4.1.0 glfw==2.11.1 ogbench==1.2.2 gymnasium==1.4.0 farama-notifications==0.0.6 \
  ml-collections==1.1.0
ls -la .whl
