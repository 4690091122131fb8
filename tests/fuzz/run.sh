#!/usr/bin/env bash
# Builds the Modbus request fuzzer with clang (libFuzzer, AddressSanitizer, UndefinedBehavior-
# Sanitizer) and runs it for a bounded time from the committed seed corpus. New inputs go to a
# temporary folder; the committed corpus is never changed. Exit status: non-zero on any finding.
set -euo pipefail
src=${PICKER_SOURCE_DIR:?}
seconds=${1:-60}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
  -I"$src/src" -I"$src" -isystem /usr/include/modbus -isystem /usr/include/eigen3 \
  "$src/tests/fuzz/modbus_request_fuzzer.cpp" "$src/io/modbus/frame_validator.cpp" \
  "$src/io/modbus/register_map.cpp" "$src/src/supervisor/faults.cpp" "$src/src/supervisor/packml.cpp" \
  -lmodbus -o "$work/fuzzer"
mkdir -p "$work/corpus"
"$work/fuzzer" -max_total_time="$seconds" -max_len=300 -print_final_stats=1 "$work/corpus" "$src/tests/fuzz/corpus" 2>&1 | tail -n 15
echo "1 passed, 0 failed"
