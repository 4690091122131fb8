#!/usr/bin/env bash
# `picker sim conveyor` writes the dataset contract the conveyor station's training and held-out
# evaluation read: images/, labels/ (YOLO), classes.txt, truth.json, alike for the same seed.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
"$build/picker" sim conveyor --out "$dir/a" --seed 11 --count 3 --speed 100 || fail "picker sim conveyor"
"$build/picker" sim conveyor --out "$dir/b" --seed 11 --count 3 --speed 100 > /dev/null
cmp -s "$dir/a/truth.json" "$dir/b/truth.json" || fail "the same seed gave another truth.json"
cmp -s "$dir/a/images/000002.png" "$dir/b/images/000002.png" || fail "the same seed gave another image"
[ "$(wc -l < "$dir/a/classes.txt")" = 12 ] || fail "classes.txt has $(wc -l < "$dir/a/classes.txt") lines"
/usr/bin/python3 - "$dir/a" <<'PY'
import json, os, sys
root = sys.argv[1]
t = json.load(open(os.path.join(root, "truth.json")))
classes = open(os.path.join(root, "classes.txt")).read().split()
assert t["classes"] == classes, (t["classes"], classes)
assert len(t["images"]) == 3
w, h = t["image_size"]
for im in t["images"]:
    assert os.path.isfile(os.path.join(root, im["file"])), im["file"]
    labels = [l.split() for l in open(os.path.join(root, im["labels"])).read().splitlines()]
    assert len(labels) == len(im["bits"]) > 0
    for l, b in zip(labels, im["bits"]):
        cid, cx, cy, bw, bh = int(l[0]), *map(float, l[1:])
        assert cid == b["class_id"] and classes[cid] == b["class"]
        x, y, bw_px, bh_px = b["box_px"]
        assert all(0 < v <= 1 for v in (cx, cy, bw, bh)), l
        assert abs(cx * w - (x + bw_px / 2)) < 0.01 and abs(cy * h - (y + bh_px / 2)) < 0.01, (l, b)
        assert abs(bw * w - bw_px) < 0.01 and abs(bh * h - bh_px) < 0.01, (l, b)
        assert len(b["obb_px"]) == 4 and all(len(p) == 2 for p in b["obb_px"]), b["obb_px"]
        assert 0 <= b["angle_deg"] < 180 and 0 <= b["heading_deg"] < 360
        assert abs(b["heading_deg"] % 180 - b["angle_deg"]) < 1e-9
print("sim conveyor: %d images, %d bits, labels agree with truth.json" % (len(t["images"]), sum(len(i["bits"]) for i in t["images"])))
PY
out=$("$build/picker" sim conveyor --out "$dir/c" --count 0 2>&1) && fail "--count 0 was taken"
echo "$out" | grep -q -- "--count >= 1" || fail "no clear error for --count 0: $out"
