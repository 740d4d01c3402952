#!/usr/bin/env bash
# The README's main command: set-up, build, run the main job on the embedded default case.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
build/bin/microgrid run --out out/default "$@"
