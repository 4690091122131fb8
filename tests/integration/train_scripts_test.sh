#!/usr/bin/env bash
# The conveyor's training scripts run from scratch on the simulator's images (no weights from
# anywhere), and what they export is what the product reads: `picker detect` loads both networks
# (the detector in YOLOv5's layout and in YOLOv8's) and runs them. A few steps only: the figures of
# a full run are in firmware_cfg/models/conveyor-bits.md.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
src=${PICKER_SOURCE_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
"$build/picker" sim conveyor --out "$dir/belt" --seed 66001 --count 4 --bits 6 > /dev/null || fail "picker sim conveyor"
/usr/bin/python3 "$src/scripts/train-conveyor-detector.py" --data "$dir/belt" --out "$dir/bits.onnx" --max-steps 3 \
  --batch 2 --threads 2 --checkpoint "$dir/bits.pt" > "$dir/detector.log" 2>&1 || { cat "$dir/detector.log"; fail "detector training"; }
grep -q "wrote $dir/bits.onnx" "$dir/detector.log" || fail "no detector written: $(tail -3 "$dir/detector.log")"
[ "$(cat "$dir/bits.classes.txt")" = "$(cat "$dir/belt/classes.txt")" ] || fail "the class names beside the model differ"
/usr/bin/python3 "$src/scripts/train-conveyor-detector.py" --data "$dir/belt" --out "$dir/bits8.onnx" \
  --checkpoint "$dir/bits.pt" --export-only yolov8 > "$dir/export.log" 2>&1 || { cat "$dir/export.log"; fail "YOLOv8 export"; }
/usr/bin/python3 "$src/scripts/train-conveyor-classifier.py" --data "$dir/belt" --out "$dir/classes.onnx" --max-steps 3 \
  --batch 8 --threads 2 > "$dir/classifier.log" 2>&1 || { cat "$dir/classifier.log"; fail "classifier training"; }
cp "$src/firmware_cfg/conveyor-calibration.yaml" "$dir/"
for model in bits.onnx bits8.onnx; do
  sed -e "s|model: models/conveyor-bits.onnx|model: $model|" -e "s|model: models/conveyor-bit-classes.onnx|model: classes.onnx|" \
      -e "s|min_score: 0.4|min_score: 0.01|" "$src/firmware_cfg/conveyor.yaml" > "$dir/conveyor.yaml"
  grep -q "model: $model" "$dir/conveyor.yaml" && grep -q "model: classes.onnx" "$dir/conveyor.yaml" || fail "config not rewritten"
  "$build/picker" detect --image "$dir/belt/images/000000.png" --config "$dir/conveyor.yaml" --json "$dir/out.json" \
    || fail "picker detect with the freshly trained $model"
  /usr/bin/python3 -c "import json,sys; j=json.load(open(sys.argv[1])); assert 'bits' in j and j['timing_ms']['total'] > 0" "$dir/out.json" \
    || fail "no JSON from picker detect with $model"
done
echo "training scripts: both networks trained, exported and read by picker detect"
