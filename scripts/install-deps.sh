#!/usr/bin/env bash
# Installs the Debian 12 system packages `orchard` needs: OpenCV 4.6 and FFmpeg 5.1
# development libraries for the bindings, clang/libclang for bindgen, pkg-config,
# fontconfig for plot text, the ffmpeg CLI (ffprobe, used by tests) and Chromium
# (headless rendering check of the HTML report).
#
# Idempotent: when every package is already present it only runs `dpkg -s` and
# returns in well under a second. Set ORCHARD_SKIP_APT=1 to skip it entirely.
set -euo pipefail

if [ "${ORCHARD_SKIP_APT:-0}" = "1" ]; then
  exit 0
fi

PACKAGES=(
  build-essential pkg-config ca-certificates clang libclang-dev
  libopencv-dev
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev libswresample-dev
  libavfilter-dev libavdevice-dev
  libfontconfig1-dev
  ffmpeg
  chromium
)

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
