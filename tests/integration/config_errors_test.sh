#!/usr/bin/env bash
# A bad configuration never half-starts the station: exit status 2 and one message naming the
# file, the key path and line, what was found and what is allowed; nothing listens.
set -u
build=${PICKER_BUILD_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
cp -r "$PICKER_SOURCE_DIR/firmware_cfg/models" "$dir/"
pass=0; failed=0
check() {  # name, sed expression, expected message fragment
  sed -e "$2" "$PICKER_SOURCE_DIR/firmware_cfg/station.yaml" > "$dir/station.yaml"
  out=$("$build/pickerd" --config "$dir/station.yaml" 2>&1); rc=$?
  if [ "$rc" = 2 ] && echo "$out" | grep -qF -- "$3" && echo "$out" | grep -q "station.yaml:[0-9]*:"; then
    pass=$((pass + 1))
  else
    failed=$((failed + 1)); echo "FAIL $1: rc=$rc: $out"
  fi
}
check unknown-key 's/  tick_ms: 5/  tick_msec: 5/' "station.tick_msec: found an unknown key"
check wrong-type 's/  port: 1502/  port: fast/' 'plc.port: found "fast"; allowed: an integer in [1, 65535]'
check out-of-range 's/  max_speed_mm_s: 1000/  max_speed_mm_s: 99999/' 'robot.max_speed_mm_s: found "99999"; allowed: a number in [1, 5000]'
check bad-writer 's/  writers: \[\]/  writers: [127.0.0.1, 192.168.10.300]/' 'plc.writers: found "192.168.10.300"; allowed: IPv4 addresses or networks, or any'
check bad-network 's|  allow_clients: \[\]|  allow_clients: [10.0.0.0/33]|' 'plc.allow_clients: found "10.0.0.0/33"'
check bad-mesh 's|models/cube_block.ply|models/nope.ply|' 'parts[2].mesh: found "models/nope.ply"'
# The conveyor station's file: the station loader's keys and its conveyor section's, alike.
cp "$PICKER_SOURCE_DIR/firmware_cfg/conveyor-calibration.yaml" "$dir/"
check_conveyor() {  # name, sed expression, expected message fragment
  sed -e "$2" "$PICKER_SOURCE_DIR/firmware_cfg/conveyor.yaml" > "$dir/conveyor.yaml"
  out=$("$build/pickerd" --config "$dir/conveyor.yaml" --check 2>&1); rc=$?
  if [ "$rc" = 2 ] && echo "$out" | grep -qF -- "$3" && echo "$out" | grep -q "conveyor.yaml:[0-9]*:"; then
    pass=$((pass + 1))
  else
    failed=$((failed + 1)); echo "FAIL $1: rc=$rc: $out"
  fi
}
check_conveyor conveyor-unknown-key 's/    speed_mm_s: 100/    speed_mms: 100/' "conveyor.belt.speed_mms: found an unknown key"
check_conveyor conveyor-slot 's/{class: PH2L, slot: 11}/{class: PH2L, slot: 14}/' 'conveyor.sorting.slots[11].slot: found "14"'
check_conveyor conveyor-parts 's/^sim:/parts:\n  - {name: x, mesh: models\/cube_block.ply}\nsim:/' 'parts: found part recipes'
check_conveyor conveyor-kind 's/  kind: conveyor/  kind: belt/' 'station.kind: found "belt"'
out=$("$build/pickerd" --config "$PICKER_SOURCE_DIR/firmware_cfg/conveyor.yaml" --check 2>&1); rc=$?
if [ "$rc" = 0 ]; then pass=$((pass + 1)); else failed=$((failed + 1)); echo "FAIL --check on the shipped conveyor file: $out"; fi
out=$("$build/pickerd" --config "$dir/missing.yaml" 2>&1); rc=$?
if [ "$rc" = 2 ] && echo "$out" | grep -q "missing.yaml: cannot open"; then pass=$((pass + 1)); else failed=$((failed + 1)); echo "FAIL missing-file: $out"; fi
out=$("$build/pickerd" --config "$PICKER_SOURCE_DIR/firmware_cfg/station.yaml" --check 2>&1); rc=$?
if [ "$rc" = 0 ]; then pass=$((pass + 1)); else failed=$((failed + 1)); echo "FAIL --check on the shipped file: $out"; fi
echo "$pass passed, $failed failed"
[ "$failed" = 0 ]
