#!/usr/bin/env bash
# Install everything dfgrasp needs on a fresh Debian/Ubuntu machine into ./.venv:
# system libraries (EGL/Mesa for offscreen MuJoCo rendering, libusb for open3d), then the
# package with its rerun, test, Ray, docs and RL extras (the Ray, site and RL tests then run
# too). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")"

SYSTEM_PACKAGES=(libusb-1.0-0 libegl1 libgl1 libgles2 libglx-mesa0 libegl-mesa0 libgl1-mesa-dri)
missing=()
for pkg in "${SYSTEM_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if ((${#missing[@]})); then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PYTHON="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# torch first, pinned: 2.13.0 installs as the CPU build (about 870 MB); an unpinned torch
# resolves to a CUDA build and gigabytes of CUDA libraries. docs/guides/learned.md: how to use a GPU build.
.venv/bin/python -m pip install -q "torch==2.13.0"
.venv/bin/python -m pip install -q -e ".[viz,dev,ray,docs,rl]"
