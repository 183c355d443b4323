#!/usr/bin/env bash
# The main job on a fresh machine: install what is missing, build (Release), run the
# paper's scene for a short default (0.05 vibration periods; set DEM_DEMO_PERIODS to change)
# and print a summary. Output: paper_demo.h5 (layout: docs/output.md).
set -euo pipefail
cd "$(dirname "$0")/.."
source tools/setup.sh
dem_install_dependencies
dem_build build Release
periods=${DEM_DEMO_PERIODS:-0.05}
# --force: each demo starts the run again over the previous demo's file.
./build/tools/dem run data/scenes/paper.toml --set run.periods="$periods" --force --out paper_demo.h5 "$@"
"${DEM_PYTHON}" tools/summarize_run.py paper_demo.h5
