#!/usr/bin/env bash
# The Debian packages of posewatch, built and used as a user would: cpack builds the three .deb files from the
# build folder, each is unpacked into a scratch root (dpkg -x, no root needed), and the unpacked files are used
# from there: the executable prints its version, /usr/bin/python3 imports the module, and a consumer project
# configures against the installed CMake package config, builds and runs.
#   tests/packaging/check_packages.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$(cd "$1" && pwd)
src=$(cd "$2" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/posewatch_packages.XXXXXX")
trap 'rm -rf "$work"' EXIT

(cd "$build" && cpack -G DEB -B "$work/debs" > "$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; exit 1; }
shopt -s nullglob
debs=("$work"/debs/*.deb)
names=()
for d in "${debs[@]}"; do names+=("$(dpkg-deb -f "$d" Package)"); done
echo "packages: ${names[*]}"
for want in posewatch libposewatch-dev; do
  [[ " ${names[*]} " == *" $want "* ]] || { echo "missing package $want"; exit 1; }
done
root="$work/root"
for d in "${debs[@]}"; do
  dpkg-deb -x "$d" "$root"
  pkg=$(dpkg-deb -f "$d" Package)
  # Every package carries its copyright file and changelog.
  for f in copyright changelog.Debian.gz; do  # policy 12.5, 12.7
    [ -f "$root/usr/share/doc/$pkg/$f" ] || { echo "$pkg: no /usr/share/doc/$pkg/$f"; exit 1; }
  done
  echo "$pkg: depends: $(dpkg-deb -f "$d" Depends)"
done

# posewatch: the executable from the unpacked tree, and its manual page.
"$root/usr/bin/posewatch" --version
[ -f "$root/usr/share/man/man1/posewatch.1.gz" ] || { echo "posewatch: no manual page"; exit 1; }

# python3-posewatch: import from the unpacked dist-packages, and the module is the one just built.
if [[ " ${names[*]} " == *" python3-posewatch "* ]]; then
  PYTHONPATH="$root/usr/lib/python3/dist-packages" /usr/bin/python3 -c \
    "import posewatch, sys; assert posewatch.__file__.startswith('$root'), posewatch.__file__; print('python3-posewatch: import posewatch', posewatch.__version__)"
fi

# libposewatch-dev: a consumer project against the unpacked config, headers and static libraries.
cmake -S "$src/tests/packaging/consumer" -B "$work/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -Dposewatch_DIR="$(dirname "$(find "$root/usr/lib" -name posewatchConfig.cmake | head -1)")" > "$work/consumer.log" 2>&1 \
  || { cat "$work/consumer.log"; exit 1; }
cmake --build "$work/consumer" >> "$work/consumer.log" 2>&1 || { cat "$work/consumer.log"; exit 1; }
"$work/consumer/consumer"
echo "packages: all checks passed"
