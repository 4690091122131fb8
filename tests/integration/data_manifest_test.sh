#!/usr/bin/env bash
# tests/data holds exactly the files its MANIFEST lists, each with the listed checksum and size.
set -euo pipefail
cd "${PICKER_SOURCE_DIR:-$(dirname "$0")/../..}/tests/data"
listed=$(grep -E '^[0-9a-f]{64}  ' MANIFEST.md)
[ -n "$listed" ] || { echo "FAIL: MANIFEST.md lists no checksums"; exit 1; }
echo "$listed" | while read -r sum path size; do
  [ -f "$path" ] || { echo "FAIL: $path is listed but missing" >&2; exit 1; }
  [ "$(stat -c %s "$path")" = "$size" ] || { echo "FAIL: $path is not $size bytes" >&2; exit 1; }
  echo "$sum  $path"
done | sha256sum --check --quiet --strict
present=$(find . -type f ! -name MANIFEST.md | sed 's|^\./||' | sort)
[ "$present" = "$(echo "$listed" | awk '{print $2}' | sort)" ] || {
  echo "FAIL: tests/data and its MANIFEST list different files"; diff <(echo "$present") <(echo "$listed" | awk '{print $2}' | sort); exit 1; }
echo "data_manifest: $(echo "$listed" | wc -l) files match"
