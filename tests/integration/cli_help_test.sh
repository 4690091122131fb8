#!/usr/bin/env bash
# Every command answers --help (and -h) with its usage on stdout and exit 0, wherever the flag
# stands; a call it cannot run, or an option its usage does not name, prints the usage on stderr
# and exits 2.
set -u
build=${PICKER_BUILD_DIR:?}
pass=0; failed=0
check() {  # expected-rc stream pattern command...
  local want=$1 stream=$2 pattern=$3; shift 3
  local out err rc
  out=$("$@" 2>/tmp/cli_help_err.$$); rc=$?; err=$(cat /tmp/cli_help_err.$$)
  local text=$out; [ "$stream" = stderr ] && text=$err
  if [ "$rc" = "$want" ] && grep -q -- "$pattern" <<< "$text"; then pass=$((pass + 1))
  else failed=$((failed + 1)); echo "FAIL: $* -> exit $rc, $stream: $(head -c 200 <<< "$text")"; fi
}
for c in perceive sim plc docs calib record telemetry; do
  check 0 stdout "usage: picker $c" "$build/picker" "$c" --help
  check 0 stdout "usage: picker $c" "$build/picker" "$c" -h
done
check 0 stdout "usage: picker sim scene" "$build/picker" sim scene --help
check 0 stdout "usage: picker perceive" "$build/picker" perceive --part x.ply --help
check 0 stdout "usage: picker COMMAND" "$build/picker" --help
check 0 stdout "usage: pickerd" "$build/pickerd" --help
check 0 stdout "usage: picker-robot-sim" "$build/picker-robot-sim" --help
check 2 stderr "usage: picker perceive" "$build/picker" perceive
check 2 stderr "usage: picker sim scene" "$build/picker" sim
check 2 stderr "usage: picker plc demo" "$build/picker" plc
check 2 stderr "usage: picker COMMAND" "$build/picker" frobnicate
check 2 stderr "unknown option --dept" "$build/picker" perceive --dept x.png --part x.ply
check 2 stderr "unknown option --seeed" "$build/picker" sim scene --out /tmp/never --seeed 3
check 2 stderr "unknown option --por" "$build/picker" plc status --por 1502
check 2 stderr "unknown option --out-dir" "$build/picker" sim scene --out-dir /tmp/never
check 2 stderr "usage: pickerd" "$build/pickerd" --confg station.yaml
check 2 stderr "usage: picker-robot-sim" "$build/picker-robot-sim" --bogus
rm -f /tmp/cli_help_err.$$
echo "$pass passed, $failed failed"
[ "$failed" = 0 ]
