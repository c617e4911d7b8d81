#!/usr/bin/env bash
# Build gradslam 0.1.0 in a throwaway venv (never the repo's .venv), for the geometry track's side-by-side run.
#   bash bench/protocol/gradslam_env.sh [VENV_DIR]      (default: results/.baselines/gradslam-venv)
# gradslam is installed with --no-deps (its setup pins open3d==0.10 and sphinx==2.2, which do not install on
# Python 3.11); we add what its import chain needs, with torch pinned to the project's 2.13.0 (the CPU build when
# one is on the find-links path). chamferdist 1.0.3 (its nearest-neighbour kernel) builds from source only after
# its `-std=c++14` is raised to c++17 (torch 2.x headers need C++17). Prints "OK <python>" on success.
set -euo pipefail
VENV="$(realpath -m "${1:-results/.baselines/gradslam-venv}")"
PY="${PYTHON:-python3}"
mkdir -p "$(dirname "$VENV")"
if [ ! -x "$VENV/bin/python" ]; then "$PY" -m venv "$VENV"; fi
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip setuptools wheel
$PIP install -q "torch==2.13.0" "numpy==1.26.4"
$PIP install -q --no-deps "gradslam==0.1.0"
# what `import gradslam` pulls in (datasets, structures, odometry), without letting pip move torch/numpy
$PIP install -q "torch==2.13.0" "numpy==1.26.4" kornia imageio natsort pyyaml tqdm opencv-python-headless plyfile plotly dash  # plotly, dash: open3d.visualization imports them
# gradslam/__init__ imports open3d (the project's version; --no-deps keeps its GUI stack out)
$PIP install -q --no-deps "open3d==0.20.0"
if ! "$VENV/bin/python" -c "import chamferdist" 2>/dev/null; then
  WORK="$(mktemp -d)"
  trap 'rm -rf "$WORK"' EXIT
  (cd "$WORK" && "$VENV/bin/python" -m pip download -q --no-deps --no-build-isolation --no-binary :all: "chamferdist==1.0.3" \
     && tar xzf chamferdist-1.0.3.tar.gz)
  SRC="$WORK/chamferdist-1.0.3"
  sed -i 's/-std=c++14/-std=c++17/g' "$SRC/setup.py"
  grep -q "c++17" "$SRC/setup.py" || { echo "chamferdist setup.py has no -std flag to raise" >&2; exit 3; }
  $PIP install -q --no-deps --no-build-isolation "$SRC"
fi
"$VENV/bin/python" -c "import torch, gradslam, chamferdist; print('OK', torch.__version__, gradslam.__file__)"
