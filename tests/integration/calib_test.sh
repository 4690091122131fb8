#!/usr/bin/env bash
# picker calib end to end: intrinsics from OpenCV's real photos (the YAML scripts read), hand-eye
# on the simulated cell (the sim robot holds a chessboard under the sim camera at 20 poses; the tool
# must recover the simulator's base_T_camera within 1 mm and 0.1 deg), refusals, and pickerd
# taking base_T_camera from the result.
set -euo pipefail
build=${PICKER_BUILD_DIR:?}
src=${PICKER_SOURCE_DIR:?}
data=${PICKER_DATA_DIR:?}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
# One number out of an OpenCV YAML matrix: key, index into its data.
matrix() { /usr/bin/python3 - "$1" "$2" "$3" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
m = re.search(sys.argv[2] + r': !!opencv-matrix.*?data: \[(.*?)\]', text, re.S)
print(float(m.group(1).split(',')[int(sys.argv[3])]))
PY
}
near() { awk -v a="$1" -v b="$2" -v tol="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d <= tol) }'; }

echo "--- intrinsics on OpenCV's left*.jpg"
"$build/picker" calib intrinsics --images "$data/opencv_calibration/left*.jpg" --board 9x6 --square-mm 25 \
  --fix-aspect-ratio --out "$dir/left.yaml" > "$dir/intrinsics.log" || { cat "$dir/intrinsics.log"; fail "intrinsics"; }
grep -q "^rms: " "$dir/left.yaml" || fail "no rms in the YAML"
grep -q "^distortion_coefficients: !!opencv-matrix" "$dir/left.yaml" || fail "no distortion_coefficients"
fx=$(matrix "$dir/left.yaml" camera_matrix 0); cx=$(matrix "$dir/left.yaml" camera_matrix 2); cy=$(matrix "$dir/left.yaml" camera_matrix 5)
rms=$(sed -n 's/^rms: //p' "$dir/left.yaml")
echo "fx $fx cx $cx cy $cy rms $rms (published 535.916 342.283 235.571 0.393)"
near "$fx" 535.916 2.68 || fail "fx $fx not within 0.5% of 535.916"
near "$cx" 342.283 2 || fail "cx $cx"
near "$cy" 235.571 2 || fail "cy $cy"
awk -v r="$rms" 'BEGIN { exit !(r <= 0.45) }' || fail "rms $rms over 0.45"
[ -s "$dir/left_report.txt" ] && [ -s "$dir/left_report.png" ] || fail "no text or PNG report"
grep -q "left02.jpg: .* OUTLIER" "$dir/left_report.txt" || fail "left02 not flagged as an outlier"

echo "--- refusals"
out=$("$build/picker" calib intrinsics --images "$data/opencv_calibration/left0[12].jpg" --out "$dir/x.yaml" 2>&1) && fail "2 views accepted"
echo "$out" | grep -q "too few views: 2 images given" || fail "too-few-views message: $out"
out=$("$build/picker" calib intrinsics --images "$data/opencv_calibration/left*.jpg" --max-rms 0.1 --out "$dir/x.yaml" 2>&1) && fail "bad rms accepted"
echo "$out" | grep -q "over the 0.100 px limit" || fail "rms-limit message: $out"
out=$("$build/picker" calib intrinsics --images "$dir/none*.png" --out "$dir/x.yaml" 2>&1) && fail "no images accepted"
echo "$out" | grep -q "no image matches" || fail "no-images message: $out"
[ ! -e "$dir/x.yaml" ] || fail "a refused calibration wrote its file"

echo "--- hand-eye on the simulated cell"
"$build/picker" calib sim-capture --config "$src/firmware_cfg/station.yaml" --out "$dir/sim" --poses 20 --seed 1 || fail "sim-capture"
"$build/picker" calib handeye --robot-poses "$dir/sim/robot_poses.yaml" --images "$dir/sim/view*.png" \
  --intrinsics "$dir/sim/intrinsics.yaml" --board 9x6 --square-mm 30 --out "$dir/handeye.yaml" > "$dir/handeye.log" \
  || { cat "$dir/handeye.log"; fail "handeye"; }
sed -n 1,12p "$dir/handeye.log"
# The simulator's camera: base_T_camera position (500, 0, 1000) mm, looking straight down (R = diag(1, -1, -1)).
/usr/bin/python3 - "$dir/handeye.yaml" <<'PY' || fail "base_T_camera not within 1 mm and 0.1 deg of the simulator's"
import math, re, sys
text = open(sys.argv[1]).read()
m = [float(x) for x in re.search(r'base_T_camera: !!opencv-matrix.*?data: \[(.*?)\]', text, re.S).group(1).split(',')]
R = [[m[0], m[1], m[2]], [m[4], m[5], m[6]], [m[8], m[9], m[10]]]
truth = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
trace = sum(R[i][k] * truth[i][k] for i in range(3) for k in range(3))
deg = math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1) / 2))))
mm = math.dist((m[3], m[7], m[11]), (500, 0, 1000))
print(f"base_T_camera off the simulator's by {mm:.3f} mm, {deg:.4f} deg")
sys.exit(0 if mm <= 1.0 and deg <= 0.1 else 1)
PY
[ -s "$dir/handeye_report.png" ] || fail "no hand-eye PNG report"
grep -q "per pose residual" "$dir/handeye_report.txt" || fail "no per-pose residuals in the report"

echo "--- degenerate motion refused"
/usr/bin/python3 - "$dir/sim/robot_poses.yaml" "$dir/flat.yaml" <<'PY'
import re, sys
lines = [l for l in open(sys.argv[1]) if 'position_mm' in l]
with open(sys.argv[2], 'w') as out:
    out.write('poses:\n')
    for i, _ in enumerate(lines):
        out.write(f'  - {{position_mm: [{500 + 5 * i}, 0, 400], rpy_deg: [180, 0, {4 * i}]}}\n')
PY
out=$("$build/picker" calib handeye --robot-poses "$dir/flat.yaml" --board-poses "$dir/flat.yaml" --out "$dir/x.yaml" 2>&1) && fail "one-axis motion accepted"
echo "$out" | grep -q "one axis only" || fail "degenerate-motion message: $out"

echo "--- pickerd takes base_T_camera from the calibration file"
cp -r "$src/firmware_cfg/models" "$dir/"
sed -e "s|  capture_timeout_ms: 2000|  capture_timeout_ms: 2000\n  calibration_file: $dir/handeye.yaml|" "$src/firmware_cfg/station.yaml" > "$dir/station.yaml"
"$build/pickerd" --config "$dir/station.yaml" --check || fail "pickerd refuses the calibrated configuration"
sed -e "s|  capture_timeout_ms: 2000|  capture_timeout_ms: 2000\n  calibration_file: $dir/left.yaml|" "$src/firmware_cfg/station.yaml" > "$dir/bad.yaml"
out=$("$build/pickerd" --config "$dir/bad.yaml" --check 2>&1) && fail "pickerd took a file without base_T_camera"
echo "$out" | grep -q "holds no base_T_camera" || fail "pickerd's message: $out"
echo PASS
