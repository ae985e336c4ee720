#!/usr/bin/env bash
# Make sure Debian's chromium is installed for the browser tests (tests/browser): Playwright drives this
# executable; it never downloads a browser of its own. A no-op when /usr/bin/chromium is already there.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
  exit 0
fi
if command -v apt-get >/dev/null 2>&1; then
  echo "installing chromium with apt-get (for the browser tests)" >&2
  bash "$(dirname "$0")/apt-get.sh" update -qq
  bash "$(dirname "$0")/apt-get.sh" install -y -qq --no-install-recommends chromium fonts-dejavu-core >/dev/null
else
  echo "warning: /usr/bin/chromium is missing and apt-get is not available; the browser tests will skip" >&2
fi
