#!/usr/bin/env bash
# Creates <repo>/.venv-torch: PyTorch (CPU use of the registry's CUDA wheel), stable-baselines3,
# Gymnasium's MuJoCo envs, h5py, safetensors, d3rlpy 2.8.1. Idempotent: does nothing when `import
# torch, stable_baselines3, gymnasium, h5py, safetensors, mujoco, d3rlpy` already works. ≈ 4 GB on disk.
#
# torch's own dependency list pulls every CUDA toolkit wheel (5.3 GB); installing torch with
# --no-deps, then its pure-Python dependencies and only the runtime libraries it links
# against, gives a venv that imports and runs on the CPU.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
VENV="$ROOT/.venv-torch"
PY="${PYTHON:-python3}"
check_base='import torch, stable_baselines3, gymnasium, h5py, safetensors, mujoco'
check="$check_base, d3rlpy"
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c "$check" 2>/dev/null; then
  echo "lab/pytorch/setup.sh: $VENV is ready: $("$VENV/bin/python" -c 'import torch, stable_baselines3 as s; print("torch", torch.__version__, "sb3", s.__version__)')"
  exit 0
fi
[ -x "$VENV/bin/python" ] || { echo "lab/pytorch/setup.sh: creating $VENV"; "$PY" -m venv "$VENV"; }
pip() { "$VENV/bin/python" -m pip install --disable-pip-version-check -q "$@"; }
if ! "$VENV/bin/python" -c "$check_base" 2>/dev/null; then
echo "lab/pytorch/setup.sh: installing torch 2.15.0 (--no-deps) and its runtime libraries (several minutes)"
pip --no-deps torch==2.15.0
pip filelock typing-extensions setuptools sympy networkx jinja2 fsspec numpy==2.4.6
pip "cuda-toolkit[cublas,cudart,cufft,cufile,cupti,cusolver,cusparse,nvjitlink,nvrtc,nvtx]==13.2.2" \
    "cuda-bindings>=13.0.3,<14" nvidia-cudnn-cu13==9.26.0.51 nvidia-cusparselt-cu13==0.8.1 \
    nvidia-nccl-cu13==2.30.7 nvidia-nvshmem-cu13==3.7.2
echo "lab/pytorch/setup.sh: installing stable-baselines3, gymnasium[mujoco], h5py, safetensors"
pip stable-baselines3==2.9.2 "gymnasium[mujoco]==1.4.0" mujoco==4.0.1 h5py==3.16.0 safetensors
fi
# d3rlpy 2.8.1 (lab/offline/, lab/pytorch/d3rlpy_sac.py) pins gymnasium==1.0.0;
# it runs with 1.4.0 (it uses gym's spaces and its own dataset/algos, not gymnasium's envs),
# so it is installed --no-deps with the other packages it imports (gym 0.26.2 for
# gym.spaces, scikit-learn for PRDC's import), leaving gymnasium 1.4.0 and torch alone.
if ! "$VENV/bin/python" -c 'import d3rlpy' 2>/dev/null; then
  echo "lab/pytorch/setup.sh: installing d3rlpy 2.8.1 (--no-deps) and what it imports"
  pip --no-deps d3rlpy==2.8.1
  pip tqdm==4.70.2 gym==0.26.2 click==8.5.1 structlog==26.1.0 colorama==0.4.6 \
      dataclasses-json==0.6.7 scikit-learn==1.9.1
fi
"$VENV/bin/python" -c "$check" && echo "lab/pytorch/setup.sh: $VENV is ready"
