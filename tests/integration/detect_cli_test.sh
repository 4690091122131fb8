#!/usr/bin/env bash
# `picker detect` on images the simulated belt made, seeds training never saw: the JSON contract
# the held-out evaluation reads (one object per bit: class, class_id, score, box_px, center_px,
# angle_deg, heading_deg, position_mm; timing_ms), what it finds against truth.json, and clear
# errors for a bad call, a bad config and an unreadable image.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
src=${PICKER_SOURCE_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
"$build/picker" sim conveyor --out "$dir/belt" --seed 77001 --count 3 > /dev/null || fail "picker sim conveyor"
for i in 0 1 2; do
  "$build/picker" detect --image "$dir/belt/images/00000$i.png" --config "$src/firmware_cfg/conveyor.yaml" \
    --json "$dir/$i.json" --image-out "$dir/$i.png" || fail "picker detect on image $i"
done
[ -s "$dir/0.png" ] || fail "no --image-out picture"
"$build/picker" detect --image "$dir/belt/images/000000.png" --config "$src/firmware_cfg/conveyor.yaml" > "$dir/stdout.json" \
  || fail "picker detect to stdout"
/usr/bin/python3 - "$dir" <<'PY'
import json, math, os, sys
root = sys.argv[1]
truth = json.load(open(os.path.join(root, "belt", "truth.json")))
stdout = json.load(open(os.path.join(root, "stdout.json")))
assert stdout["bits"] == json.load(open(os.path.join(root, "0.json")))["bits"], "stdout and --json differ"
found = right = total = 0
for i, im in enumerate(truth["images"]):
    out = json.load(open(os.path.join(root, "%d.json" % i)))
    assert set(out) >= {"bits", "timing_ms", "image"}, out.keys()
    assert set(out["timing_ms"]) >= {"detection", "orientation", "total"}, out["timing_ms"]
    for b in out["bits"]:
        assert set(b) >= {"class", "class_id", "score", "box_px", "center_px", "angle_deg", "heading_deg", "position_mm"}, b
        assert truth["classes"][b["class_id"]] == b["class"], b
        assert len(b["box_px"]) == 4 and len(b["center_px"]) == 2 and len(b["position_mm"]) == 2, b
        assert 0 <= b["angle_deg"] < 180 and 0 <= b["heading_deg"] < 360 and 0 < b["score"] <= 1, b
    for t in im["bits"]:
        total += 1
        near = [b for b in out["bits"] if math.dist(b["center_px"], t["center_px"]) < 8]
        if not near:
            continue
        b = near[0]
        found += 1
        d = abs(b["angle_deg"] - t["angle_deg"]) % 180
        h = abs(b["heading_deg"] - t["heading_deg"]) % 360
        ok = (b["class"] == t["class"] and min(d, 180 - d) < 3 and min(h, 360 - h) < 90
              and math.dist(b["position_mm"], t["center_mm"]) < 2)
        right += ok
        if not ok:
            print("off:", t["class"], t["center_px"], t["angle_deg"], t["heading_deg"], "->", b)
    assert len(out["bits"]) <= len(im["bits"]) + 1, "more than one stray detection in image %d" % i
print("picker detect: %d of %d bits found, %d right in class, angle, heading and position" % (found, total, right))
assert found >= total - 1 and right >= total - 2, (found, right, total)
PY
out=$("$build/picker" detect --image "$dir/belt/images/000000.png" 2>&1) && fail "no --config was taken"
echo "$out" | grep -q "usage: picker detect" || fail "no usage for a missing --config: $out"
sed 's|model: models/conveyor-bits.onnx|model: models/none.onnx|' "$src/firmware_cfg/conveyor.yaml" > "$dir/bad.yaml"
cp "$src/firmware_cfg/conveyor-calibration.yaml" "$dir/"
out=$("$build/picker" detect --image "$dir/belt/images/000000.png" --config "$dir/bad.yaml" 2>&1) && fail "a missing model was taken"
echo "$out" | grep -q "conveyor.detector.model" || fail "the error does not name conveyor.detector.model: $out"
echo "not a png" > "$dir/junk.png"
out=$("$build/picker" detect --image "$dir/junk.png" --config "$src/firmware_cfg/conveyor.yaml" 2>&1) && fail "a junk image was taken"
echo "$out" | grep -q "junk.png: not a readable image" || fail "no clear error for a junk image: $out"
echo "picker detect: contract and errors hold"
