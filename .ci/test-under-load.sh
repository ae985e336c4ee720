#!/usr/bin/env bash
# `make test` ROUNDS times in a row (default 3) beside a 2-process CPU load: stress-ng --cpu 2 (Debian), or two
# Python busy loops where stress-ng is missing. A test that fails because the machine is busy is a bug in the
# test (docs/architecture.md, "Time"); each round's wall time and result are printed at the end.
set -uo pipefail
ROUNDS="${ROUNDS:-3}"
MAKE="${MAKE:-make}"
PY="${PYTHON:-python3}"
pids=()
if command -v stress-ng >/dev/null 2>&1; then
  stress-ng --cpu 2 --quiet &
  pids+=("$!")
  load="stress-ng --cpu 2"
else
  for _ in 1 2; do
    "$PY" -c 'while True: pass' &
    pids+=("$!")
  done
  load="two Python busy loops"
fi
stop_load() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; }
trap stop_load EXIT
echo "load beside the tests: $load (pids ${pids[*]})" >&2
results=()
status=0
for i in $(seq 1 "$ROUNDS"); do
  t0=$(date +%s)
  if "$MAKE" test; then r=passed; else r=FAILED; status=1; fi
  results+=("round $i: $r in $(( $(date +%s) - t0 )) s")
  [ "$r" = passed ] || break
done
printf '%s\n' "make test beside $load:" "${results[@]}"
exit "$status"
