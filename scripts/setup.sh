#!/usr/bin/env bash
# Set up a virtual environment with raps-rl and its test tools on a fresh Debian/Ubuntu machine.
# System packages: EGL + Mesa for headless MuJoCo rendering, ffmpeg-capable video writing comes from
# imageio-ffmpeg (a wheel), so nothing else is needed.
set -euo pipefail
VENV=${1:-.venv}

if ! ldconfig -p 2>/dev/null | grep -q libEGL.so; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libgl1 libgles2 libosmesa6 >/dev/null
  else
    echo "setup: libEGL is missing; install it (Debian/Ubuntu: sudo apt-get install libegl1 libgl1)" >&2
    exit 1
  fi
fi

# The environment takes about 3.5 GiB (torch, robosuite's assets, ray); a full disk otherwise shows up
# only as pip's "No space left on device" halfway through.
mkdir -p "$(dirname "$VENV")"
free_kib=$(df -Pk "$(dirname "$VENV")" 2>/dev/null | awk 'NR == 2 {print $4}' || true)
if [ -n "$free_kib" ] && [ "$free_kib" -lt $((4 * 1024 * 1024)) ]; then
  echo "setup: warning: $((free_kib / 1024)) MiB free where $VENV goes; the install needs about 3.5 GiB" >&2
fi

python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
# On CPU machines install the CPU build of torch first; the [rl] extra's range then keeps it.
if ! "$VENV/bin/python" -c "import torch" 2>/dev/null; then
  "$VENV/bin/python" -m pip install -q "torch==2.13.0"
fi
# sweep: Ray Tune and PyYAML for `raps sweep` (experiment files on a local Ray or a cluster);
# data: minari for `raps data` (offline datasets).
"$VENV/bin/python" -m pip install -q -e ".[rl,kitchen,robosuite,sweep,data,dev]"
# robosuite without its declared dependencies: its mink pin wants numpy<2 (see pyproject.toml).
"$VENV/bin/python" -m pip install -q --no-deps "robosuite>=1.5,<1.6"
