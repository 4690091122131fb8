#!/usr/bin/env bash
# The committed docs are what the code generates: the register map, PackML table and config keys
# cannot disagree with the code.
set -u
build=${PICKER_BUILD_DIR:?}
cd "$PICKER_SOURCE_DIR"
pass=0; failed=0
for pair in "plc:docs/plc-interface.md" "packml:docs/packml.md" "faults:docs/faults.md" "config:docs/configuration.md"; do
  what=${pair%%:*}; file=${pair#*:}
  if diff -u "$file" <("$build/picker" docs "$what") > /dev/null; then
    pass=$((pass + 1))
  else
    failed=$((failed + 1))
    echo "FAIL: $file is stale; regenerate: build/picker docs $what > $file"
    diff -u "$file" <("$build/picker" docs "$what") | head -20
  fi
done
echo "$pass passed, $failed failed"
[ "$failed" = 0 ]
