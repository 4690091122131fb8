#!/bin/bash
# scripts/check-layers must fail on a tree that breaks the order: an include upwards, one that
# climbs with "..", and a folder with no layer. Each is named with its file and line.
set -u
check="$1"
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
mkdir -p "$tree"/src/core "$tree"/src/supervisor "$tree"/src/newthing "$tree"/io "$tree"/services
echo '#include "supervisor/x.hpp"' > "$tree"/src/core/a.hpp
echo '#include "../core/a.hpp"' > "$tree"/src/supervisor/x.hpp
echo '#include "core/a.hpp"' > "$tree"/src/supervisor/y.cpp
: > "$tree"/src/newthing/z.cpp
out=$(/usr/bin/python3 "$check" --root "$tree" 2>&1)
rc=$?
echo "$out"
fail=0
[ "$rc" -eq 1 ] || { echo "FAIL: exit status $rc, expected 1"; fail=1; }
grep -q '^src/core/a.hpp:1: src/core (layer 0) includes "supervisor/x.hpp"' <<<"$out" || { echo "FAIL: the upward include is not named"; fail=1; }
grep -q '^src/supervisor/x.hpp:1: "../core/a.hpp" climbs' <<<"$out" || { echo "FAIL: the climbing include is not named"; fail=1; }
grep -q '^src/newthing/z.cpp: folder src/newthing has no layer' <<<"$out" || { echo "FAIL: the folder with no layer is not named"; fail=1; }
grep -q 'y.cpp' <<<"$out" && { echo "FAIL: a downward include was reported"; fail=1; }
exit $fail
