#!/usr/bin/env bash
# Modbus load: requests per second and p99 response time with 4 clients polling the station's 33
# status registers while it picks, against the bare libmodbus yardstick (../shared/tools) in the
# same run, interleaved. Also the station's mean cycle time with and without the load.
# Usage: tests/bench/modbus_load.sh [requests-per-client]   (from the repository root, after a build)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
# The yardstick is not part of this repository: name where it is with PICKER_MODBUS_LOAD_TOOLS.
tools=${PICKER_MODBUS_LOAD_TOOLS:-$root/../shared/tools/modbus-load}
if [ ! -f "$tools/server.c" ] || [ ! -f "$tools/loadclient.c" ]; then
  echo "modbus_load.sh: no server.c and loadclient.c in $tools (set PICKER_MODBUS_LOAD_TOOLS to the yardstick's folder)" >&2
  exit 2
fi
reqs=${1:-20000}
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
gcc -O2 -o "$work/server" "$tools/server.c" -lmodbus
gcc -O2 -o "$work/loadclient" "$tools/loadclient.c" -lmodbus
"$work/server" 300 > /dev/null 2>&1 &
cp -r "$root/firmware_cfg/models" "$work/"
sed -e "s/  port: 1502/  port: 15021/" -e "s|/var/tmp/picker/scans|$work/scans|" \
    -e "s/  heartbeat_timeout_ms: 1000/  heartbeat_timeout_ms: 0/" -e "s/  max_clients: 4/  max_clients: 8/" "$root/firmware_cfg/station.yaml" > "$work/station.yaml"
cycle_mean() { sed -n 's/^cycle time *mean \([0-9.]*\) s.*/\1/p' "$1"; }
run_station() {  # $1: with load (1) or not (0); prints the demo's cycle time
  "$root/build/pickerd" --config "$work/station.yaml" > "$work/pickerd.log" 2>&1 &
  local pid=$!
  "$root/build/picker" plc demo --port 15021 --timeout 25 > "$work/demo.txt" 2>&1 &
  local demo=$!
  if [ "$1" = 1 ]; then
    sleep 2
    echo "station   : $("$work/loadclient" 4 "$reqs" 15021 127.0.0.1 33 0 | tail -n 1)"
    echo "reference : $("$work/loadclient" 4 "$reqs" 15020 | tail -n 1)"
    echo "station   : $("$work/loadclient" 4 "$reqs" 15021 127.0.0.1 33 0 | tail -n 1)"
  fi
  wait "$demo" || true
  kill -TERM "$pid"; wait "$pid" || true
  echo "cycle time mean $(cycle_mean "$work/demo.txt") s ($( [ "$1" = 1 ] && echo polled || echo not polled))"
}
echo "reference : $("$work/loadclient" 4 "$reqs" 15020 | tail -n 1)"
run_station 1
run_station 0
