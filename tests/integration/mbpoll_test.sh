#!/usr/bin/env bash
# pickerd driven by mbpoll (Debian's Modbus master): Reset, Start, parts counted, Stop, then
# SIGTERM gives a clean exit. mbpoll: -0 for 0-based addresses, -B for high word first.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${PICKER_BUILD_DIR:?}
dir=$(mktemp -d)
trap 'kill $pid 2>/dev/null || true; rm -rf "$dir"' EXIT
. "$here/pickerd_env.sh"
"$build/pickerd" --config "$dir/station.yaml" > "$dir/log" 2>&1 &
pid=$!
ir32() { mb -t 3:int -B -r "$1" -c 1 | sed -n 's/^\[[0-9]*\]:[[:space:]]*//p'; }
fail() { echo "FAIL: $*"; tail -n 20 "$dir/log"; exit 1; }
wait_state() {
  for _ in $(seq 1 300); do [ "$(ir 0)" = "$1" ] && return 0; sleep 0.1; done
  fail "state $1 not reached (state $(ir 0))"
}
for _ in $(seq 1 100); do mb -t 3 -r 0 -c 1 >/dev/null 2>&1 && break; sleep 0.1; done
[ "$(ir 0)" = 2 ] || fail "boots in Stopped"
mbw 0 1 1 1 >/dev/null || fail "write Reset"          # CntrlCmd=Reset, CmdSeq=1, Production
wait_state 4
[ "$(ir 2)" = 1 ] || fail "CmdAck follows CmdSeq"
mbw 0 9 2 1 >/dev/null || fail "write Clear"          # Clear is rejected in Idle
sleep 0.2
[ "$(ir 3)" = 1 ] || fail "CmdResult 1 for Clear in Idle"
out=$(mbw 0 42 3 1 2>&1 || true)                       # CntrlCmd 42: exception 03
echo "$out" | grep -qi "illegal data value" || fail "exception 03 on CntrlCmd 42: $out"
mbw 0 2 4 1 >/dev/null || fail "write Start"
wait_state 6
for _ in $(seq 1 600); do [ "$(ir32 7)" -ge 2 ] && break; sleep 0.1; done
placed=$(ir32 7)
[ "$placed" -ge 2 ] || fail "parts counted ($placed)"
echo "placed $placed parts"
mbw 0 3 5 1 >/dev/null || fail "write Stop"
wait_state 2
[ "$(ir 4)" = 1 ] || fail "StopReason 1 after Stop"
# SIGTERM: Stopping, then exit 0.
mbw 0 1 6 1 >/dev/null; wait_state 4
mbw 0 2 7 1 >/dev/null; wait_state 6
kill -TERM "$pid"
rc=0; wait "$pid" || rc=$?
[ "$rc" = 0 ] || fail "pickerd exit status $rc after SIGTERM"
grep -q "signal Terminated: stopping" "$dir/log" || fail "SIGTERM logged"
grep -q "Stopping -> Stopped" "$dir/log" || fail "went through Stopping"
echo "1 passed, 0 failed"
