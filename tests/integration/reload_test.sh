#!/usr/bin/env bash
# SIGHUP (systemctl reload, the package's upgrade) never cuts a cycle short: pickerd keeps running
# the cycle and exits 75 (restart) only once the station is Stopped; at once when it already is.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
dir=$(mktemp -d)
pid=
trap '[ -n "$pid" ] && kill $pid 2>/dev/null; rm -rf "$dir"' EXIT
. "$(dirname "$0")/pickerd_env.sh"
fail() { echo "FAIL: $*"; tail -n 20 "$dir/log"; exit 1; }
wait_state() {
  for _ in $(seq 1 300); do [ "$(ir 0)" = "$1" ] && return 0; sleep 0.1; done
  fail "state $1 not reached (state $(ir 0))"
}
start() {
  "$build/pickerd" --config "$dir/station.yaml" > "$dir/log" 2>&1 &
  pid=$!
  for _ in $(seq 1 100); do mb -t 3 -r 0 -c 1 >/dev/null 2>&1 && break; sleep 0.1; done
}
ended() {  # waits up to 5 s for pickerd to end; its exit status in $rc
  for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && fail "pickerd still runs"
  rc=0; wait "$pid" || rc=$?; pid=
}

# Stopped: the restart is at once.
start
[ "$(ir 0)" = 2 ] || fail "boots in Stopped"
kill -HUP "$pid"
ended; [ "$rc" = 75 ] || fail "SIGHUP in Stopped: exit $rc, not 75"
grep -q "restarting as requested: Stopped" "$dir/log" || fail "no restart line"

# Mid-cycle: it waits; Stop lets it go.
start
mbw 0 1 1 1 >/dev/null || fail "write Reset"
wait_state 4
mbw 0 2 2 1 >/dev/null || fail "write Start"
wait_state 6
kill -HUP "$pid"
sleep 2
kill -0 "$pid" 2>/dev/null || fail "SIGHUP ended pickerd mid-cycle"
[ "$(ir 0)" = 6 ] || fail "SIGHUP left Execute (state $(ir 0))"
grep -q "restart requested (SIGHUP)" "$dir/log" || fail "no restart-pending line"
mbw 0 3 3 1 >/dev/null || fail "write Stop"
ended; [ "$rc" = 75 ] || fail "after Stop: exit $rc, not 75"
grep -q "restarting as requested: Stopped" "$dir/log" || fail "no restart line after Stop"
echo "PASS"
