#!/usr/bin/env bash
# Make sure the interpreter given as $1 exists and can create virtual environments; on a Debian machine
# without them, install the system packages (we run as root in CI).
set -euo pipefail
py="${1:-python3}"
if command -v "$py" >/dev/null 2>&1 && "$py" -c 'import venv, ensurepip' >/dev/null 2>&1; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1; then
  echo "installing python3 and python3-venv with apt-get" >&2
  bash "$(dirname "$0")/apt-get.sh" update -qq
  bash "$(dirname "$0")/apt-get.sh" install -y -qq python3 python3-venv python3-dev >/dev/null
else
  echo "error: $py with the venv module is required (Python 3.11)" >&2
  exit 1
fi
