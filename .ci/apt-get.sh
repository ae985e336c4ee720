#!/usr/bin/env bash
# apt-get with its arguments, waiting (up to 10 min) while another apt process holds apt's locks: apt 2.6's
# DPkg::Lock::Timeout covers dpkg's lock but not `update`'s lists lock, so a second set-up started beside a first
# one (two checkouts on one machine, or a fresh machine's own apt run at boot) failed at once with
# "Could not get lock /var/lib/apt/lists/lock". Any other failure is returned as it is.
set -uo pipefail
deadline=$(( $(date +%s) + 600 ))
while true; do
  err=$(mktemp)
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 "$@" 2>"$err"
  rc=$?
  cat "$err" >&2
  if [ "$rc" = 0 ] || ! grep -qE "Could not get lock|Unable to lock" "$err" || [ "$(date +%s)" -ge "$deadline" ]; then
    rm -f "$err"
    exit "$rc"
  fi
  rm -f "$err"
  echo "apt-get: another apt process holds the lock; retrying in 5 s" >&2
  sleep 5
done
