#!/usr/bin/env bash
# Build .venv-lerobot (LeRobot's dataset reader, for `make test-dataset`) once; a stamp file makes it a no-op after.
# torch first, from the on-disk CPU wheel (torch==2.13.0), so nothing pulls a CUDA build; then torchvision of the
# same release, then lerobot without its dependency list (it caps torch below 2.11), then the packages its dataset
# code imports (.ci/lerobot-requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
V=.venv-lerobot
STAMP="$V/.lerobot-installed"
[ -f "$STAMP" ] && [ "$STAMP" -nt .ci/lerobot-requirements.txt ] && [ "$STAMP" -nt .ci/ensure-lerobot.sh ] && exit 0
start=$(date +%s)
test -x "$V/bin/python" || "$PYTHON" -m venv "$V"
"$V/bin/python" -m pip install -q --upgrade pip
"$V/bin/python" -m pip install -q torch==2.13.0
"$V/bin/python" -m pip install -q torchvision==0.28.0 torch==2.13.0
"$V/bin/python" -m pip install -q --no-deps lerobot==0.4.4
"$V/bin/python" -m pip install -q -r .ci/lerobot-requirements.txt torch==2.13.0
"$V/bin/python" -c "import runpy; runpy.run_path('tests/dataset/torchvision_cpu.py'); import lerobot.datasets.lerobot_dataset" >/dev/null
touch "$STAMP"
echo "built $V in $(( $(date +%s) - start )) s, $(du -sm "$V" | cut -f1) MB"
