#!/usr/bin/env bash
# picker perceive with every perception.method on a part model the configuration does not name,
# and on bad models: JSON or a clear error naming the file, never a signal.
set -u
build=${PICKER_BUILD_DIR:?}
src=${PICKER_SOURCE_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
pass=0; failed=0
ok() { pass=$((pass + 1)); }
fail() { failed=$((failed + 1)); echo "FAIL: $*"; }

"$build/picker" sim scene --config "$src/firmware_cfg/station.yaml" --part 2 --count 4 --seed 7 --out "$dir/scene" > /dev/null \
  || { echo "FAIL: sim scene"; exit 1; }
cp "$src/firmware_cfg/models/cube_block.ply" "$dir/other_block.ply"   # the same shape, not the configured file
for method in "pca_icp" "features shot gc" "features fpfh hough"; do
  set -- $method
  cfg="$dir/station-$1-${2:-}-${3:-}.yaml"
  sed -e "s|^  method: pca_icp|  method: $1|" -e "s|models/|$src/firmware_cfg/models/|" "$src/firmware_cfg/station.yaml" > "$cfg"
  [ -n "${2:-}" ] && sed -i -e "s|^  method: $1|  method: $1\n  descriptor: $2\n  grouping: $3|" "$cfg"
  "$build/picker" perceive --config "$cfg" --depth "$dir/scene/depth.png" --camera "$dir/scene/camera.yaml" \
      --part "$dir/other_block.ply" --json "$dir/out.json" 2> "$dir/err"
  rc=$?
  if [ $rc -ne 0 ]; then fail "$method: exit $rc: $(head -c 300 "$dir/err")"; continue; fi
  python3 -c "import json,sys; d=json.load(open('$dir/out.json')); assert 'objects' in d and 'timing_ms' in d" \
    && ok || fail "$method: output is not the perceive JSON"
done

# Bad models: an empty file, text that is no mesh, a cloud with no points, a missing file.
: > "$dir/empty.ply"
echo "not a mesh" > "$dir/garbage.stl"
printf 'VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n' > "$dir/none.pcd"
for model in empty.ply garbage.stl none.pcd missing.obj; do
  "$build/picker" perceive --config "$src/firmware_cfg/station.yaml" --depth "$dir/scene/depth.png" \
      --camera "$dir/scene/camera.yaml" --part "$dir/$model" > /dev/null 2> "$dir/err"
  rc=$?
  if [ $rc -ge 128 ]; then fail "$model: killed by signal $((rc - 128))"
  elif [ $rc -eq 0 ]; then fail "$model: accepted"
  elif ! grep -q "$model" "$dir/err"; then fail "$model: the error does not name the file: $(head -c 300 "$dir/err")"
  else ok; fi
done
echo "$pass passed, $failed failed"
[ "$failed" = 0 ]
