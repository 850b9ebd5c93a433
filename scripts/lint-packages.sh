#!/usr/bin/env bash
# lintian on the Debian packages of `make package`. A tag listed in packaging/lintian-expected.txt (each with the
# reason it is accepted; README "Debian packages") is reported and tolerated; any other error or warning fails.
#   scripts/lint-packages.sh DIR_WITH_DEBS
set -euo pipefail
dir=${1:?usage: lint-packages.sh DIR_WITH_DEBS}
here=$(cd "$(dirname "$0")/.." && pwd)
if ! command -v lintian > /dev/null; then
  echo "lint-packages: lintian is not installed (POSEWATCH_DEPS_PACKAGE=1 scripts/install-deps.sh)" >&2
  exit 1
fi
expected=$(awk '!/^#/ && NF {print $1}' "$here/packaging/lintian-expected.txt")
status=0
for deb in "$dir"/*.deb; do
  out=$(lintian --tag-display-limit 0 "$deb" 2>&1 || true)
  echo "== $(basename "$deb")"
  while IFS= read -r line; do
    [ -z "$line" ] && continue
    tag=$(echo "$line" | awk '{print $3}')
    kind=${line:0:1}
    if echo "$expected" | grep -qx -- "$tag"; then
      echo "   expected: $line"
    elif [ "$kind" = E ] || [ "$kind" = W ]; then
      echo "   NEW:      $line"
      status=1
    else
      echo "   info:     $line"
    fi
  done <<< "$out"
done
[ $status -eq 0 ] && echo "lint-packages: no errors or warnings beyond packaging/lintian-expected.txt"
exit $status
