#!/usr/bin/env bash
# The station on heaps: pickerd on firmware_cfg/heap.yaml with one part type and one heap per seed,
# driven by `picker plc demo` as scripts/demo drives it (Reset, Start, until it suspends), and the
# parts placed, the grasp attempts and failures, the pushes (cycle.push) and the parts left in the
# bin summed over the heaps.
#
# usage: tests/bench/heap_station.sh PART_INDEX PART_COUNT SEED... (run from the repository root
# after scripts/build; PART_INDEX indexes heap.yaml's parts)
set -euo pipefail
part=$1 count=$2
shift 2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
placed=0 attempts=0 failed=0 left=0 pushes=0
for seed in "$@"; do
  sed -e "s#mesh: models/#mesh: $PWD/firmware_cfg/models/#" \
      -e "s/^  part_count: .*/  part_count: $count/" -e "s/^  seed: .*/  seed: $seed/" \
      -e "s/^  part_index: .*/  part_index: $part/" firmware_cfg/heap.yaml > "$dir/heap.yaml"
  build/pickerd --config "$dir/heap.yaml" > "$dir/pickerd.log" 2>&1 &
  pid=$!
  build/picker plc demo --host 127.0.0.1 --port 1502 --part "$part" > "$dir/demo.txt" 2>&1 || true
  kill -TERM "$pid"
  wait "$pid" || true
  p=$(awk '/^parts placed/ {print $3}' "$dir/demo.txt")
  a=$(awk '/^grasp attempts/ {print $3}' "$dir/demo.txt")
  f=$(awk '/^grasp attempts/ {gsub(/\(/, "", $4); print $4}' "$dir/demo.txt")
  in_bin=$count  # a pile leaves none outside the bin
  reason=$(grep -o 'Suspended ([^)]*)' "$dir/pickerd.log" | tail -1)
  n=$(grep -c 'pushing one over' "$dir/pickerd.log" || true)
  echo "seed $seed: $in_bin in the bin, placed $p, attempts $a, failed $f, pushes $n, ${reason:-no suspend}"
  grep 'closed empty' "$dir/pickerd.log" | sed 's/^/    /' || true
  placed=$((placed + p)) attempts=$((attempts + a)) failed=$((failed + f)) left=$((left + in_bin - p)) pushes=$((pushes + n))
done
echo "part $part, $# heaps of $count: placed $placed, left in the bin $left, grasp attempts $attempts, failed $failed, pushes $pushes"
