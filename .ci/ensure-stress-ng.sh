#!/usr/bin/env bash
# Make sure Debian's stress-ng is installed for `make test-under-load` (the 2-process CPU load beside the tests).
# A no-op when it is already there; without apt-get the target falls back to a Python busy loop.
set -euo pipefail
if command -v stress-ng >/dev/null 2>&1; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "installing stress-ng with apt-get (for make test-under-load)" >&2
  bash "$(dirname "$0")/apt-get.sh" update -qq
  bash "$(dirname "$0")/apt-get.sh" install -y -qq --no-install-recommends stress-ng >/dev/null
else
  echo "warning: stress-ng is missing and cannot be installed here; make test-under-load uses a Python busy loop" >&2
fi
