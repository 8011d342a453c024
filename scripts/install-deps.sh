#!/usr/bin/env bash
# Installs the Debian 12 system packages `orchard` needs: OpenCV 4.6 and FFmpeg 5.1
# development libraries for the bindings, clang/libclang for bindgen, pkg-config,
# fontconfig for plot text, and for the tests: the ffmpeg CLI (ffprobe),
# Chromium (headless rendering check of the HTML report), exiftool (the camera
# tests compare the radiometric decoders pixel for pixel with its raw images),
# and Slurm with munge (scripts/test-slurm.sh runs a real single-node Slurm).
#
#   scripts/install-deps.sh               # everything (build and tests)
#   scripts/install-deps.sh --build-only  # what building and running orchard needs (the Containerfile)
#
# Idempotent: when every package is already present it only runs `dpkg -s` and
# returns in well under a second. Set ORCHARD_SKIP_APT=1 to skip it entirely.
set -euo pipefail

if [ "${ORCHARD_SKIP_APT:-0}" = "1" ]; then
  exit 0
fi
build_only=0
if [ "${1:-}" = "--build-only" ]; then
  build_only=1
fi

PACKAGES=(
  build-essential pkg-config ca-certificates clang libclang-dev
  libopencv-dev
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev libswresample-dev
  libavfilter-dev libavdevice-dev
  libfontconfig1-dev
)
TEST_PACKAGES=(
  ffmpeg
  chromium
  libimage-exiftool-perl
  slurm-wlm munge
)
if [ "$build_only" = 0 ]; then
  PACKAGES+=("${TEST_PACKAGES[@]}")
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg -s "$p" >/dev/null 2>&1; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi

echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done" >&2
