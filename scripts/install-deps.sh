#!/usr/bin/env bash
# Installs, with apt, exactly the Debian packages posewatch needs.
# Idempotent: when everything is present it does nothing (no apt-get update) and returns in seconds.
# Works as root, or through sudo for a normal user.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libopencv-dev libtorch-dev
  libopenblas0-openmp libtcmalloc-minimal4
  libzip-dev zlib1g-dev nlohmann-json3-dev libcli11-dev
  libgloo-dev libonnx-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  pybind11-dev python3-dev python3-numpy python3-pytest
  opencv-doc chromium
)
# `make fuzz` only (libFuzzer needs clang and its runtime); `make test` and `make demo` never need them.
if [ "${POSEWATCH_DEPS_FUZZ:-0}" = 1 ]; then PACKAGES+=(clang-14 libclang-rt-14-dev); fi
# `make package` only: lintian checks the packages it builds.
if [ "${POSEWATCH_DEPS_PACKAGE:-0}" = 1 ]; then PACKAGES+=(lintian); fi
# The README's analysis scripts only (scripts/facing-upper-bound.py trains a CNN with Debian's PyTorch; the ONNX
# files are also checked with python3-onnx): never needed by `make test` or `make demo`.
if [ "${POSEWATCH_DEPS_ANALYSIS:-0}" = 1 ]; then PACKAGES+=(python3-torch python3-opencv python3-onnx); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
