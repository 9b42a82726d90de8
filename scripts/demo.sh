#!/usr/bin/env bash
# Sets everything up, builds, and runs the main job on the built-in default: a simulated voyage.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh --target lodestar
build/bin/lodestar demo --output "${1:-out/demo}"
