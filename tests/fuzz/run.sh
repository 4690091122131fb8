#!/usr/bin/env bash
# Builds one fuzz target with clang (libFuzzer, AddressSanitizer, UndefinedBehaviorSanitizer) and
# runs it for a bounded time from its committed seed corpus (corpus/TARGET). New inputs go to a
# temporary folder; the committed corpus is never changed. Exit status: non-zero on any finding.
#   run.sh TARGET SECONDS     TARGET: modbus_request config camera_yaml calibration mesh depth dds
# SECONDS 0 runs the committed corpus once (every past finding among it) and nothing more.
# PICKER_FUZZ_FLAGS adds libFuzzer flags: a long run over a target with a known third-party finding
# (KNOWN.md) goes on past it with "-fork=1 -ignore_timeouts=1".
set -euo pipefail
src=${PICKER_SOURCE_DIR:?}
target=${1:?target}
seconds=${2:-60}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cxx=(clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
     -I"$src/src" -I"$src" -isystem /usr/include/eigen3)
loader() {  # number, sources..., then -- libraries
  local n=$1; shift
  local sources=() libs=()
  while [ $# -gt 0 ] && [ "$1" != -- ]; do sources+=("$src/$1"); shift; done
  [ $# -gt 0 ] && shift
  libs=("$@")
  "${cxx[@]}" -DPICKER_FUZZ_TARGET="$n" -isystem /usr/include/pcl-1.13 -isystem /usr/include/opencv4 \
    "$src/tests/fuzz/loaders_fuzzer.cpp" "${sources[@]}" "$src/src/core/log.cpp" "${libs[@]}" -o "$work/fuzzer"
}
max_len=4096
extra=()
case "$target" in
  modbus_request)
    "${cxx[@]}" -isystem /usr/include/modbus \
      "$src/tests/fuzz/modbus_request_fuzzer.cpp" "$src/io/modbus/frame_validator.cpp" \
      "$src/io/modbus/register_map.cpp" "$src/src/core/plc_codes.cpp" \
      -lmodbus -o "$work/fuzzer"
    max_len=300 ;;
  config)
    loader 1 src/core/config.cpp src/core/config_reader.cpp src/core/camera_yaml.cpp src/core/mesh.cpp \
      -- -lyaml-cpp -lassimp ;;
  camera_yaml)
    loader 2 src/core/camera_yaml.cpp src/core/config_reader.cpp -- -lyaml-cpp ;;
  calibration)
    loader 3 src/calibration/calibration_file.cpp src/calibration/pose_io.cpp -- -lopencv_core -lyaml-cpp
    # OpenCV's FileStorage sizes a matrix from the file ("rows: 68719476736"): the allocation fails,
    # OpenCV throws, and the loader returns the error, which is what is checked here.
    export ASAN_OPTIONS=allocator_may_return_null=1
    extra=(-malloc_limit_mb=1048576) ;;
  mesh)
    loader 4 src/core/mesh.cpp -- -lassimp
    max_len=20000 ;;
  depth)
    loader 5 src/camera/file_camera.cpp src/core/camera_yaml.cpp src/core/config_reader.cpp \
      -- -lpcl_io -lpcl_common -lopencv_core -lopencv_imgcodecs -lyaml-cpp
    max_len=20000 ;;
  dds)
    idlc -x final -o "$work" "$src/io/dds/picker_msgs.idl"
    clang -O1 -g -fsanitize=address,undefined -c "$work/picker_msgs.c" -I"$work" -o "$work/picker_msgs.o"
    "${cxx[@]}" -I"$work" "$src/tests/fuzz/dds_fuzzer.cpp" "$src/src/motion/robot_link_messages.cpp" \
      "$work/picker_msgs.o" -lddsc -o "$work/fuzzer"
    max_len=2000 ;;
  *) echo "run.sh: unknown target '$target'" >&2; exit 2 ;;
esac
mkdir -p "$work/corpus"
if [ "$seconds" = 0 ]; then extra+=(-runs=0); fi
read -r -a flags <<< "${PICKER_FUZZ_FLAGS:-}"
extra+=("${flags[@]}")
LSAN_OPTIONS="suppressions=$src/tests/fuzz/lsan.supp:print_suppressions=0" \
  PICKER_SOURCE_DIR="$src" PICKER_FUZZ_DIR="$work/files" "$work/fuzzer" -max_total_time="$seconds" -max_len="$max_len" \
  -print_final_stats=1 -rss_limit_mb=4096 -timeout=20 "${extra[@]}" -artifact_prefix="$work/" "$work/corpus" "$src/tests/fuzz/corpus/$target" > "$work/log" 2>&1 || {
  grep -m1 -A30 "ERROR\|ABORTING" "$work/log" || tail -n 60 "$work/log"
  for f in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
    [ -f "$f" ] && { mkdir -p "$src/build/fuzz-findings"; cp "$f" "$src/build/fuzz-findings/$target-$(basename "$f")"; echo "finding kept: build/fuzz-findings/$target-$(basename "$f")"; }
  done
  exit 1
}
tail -n 8 "$work/log"
echo "1 passed, 0 failed"
