#!/usr/bin/env bash
# Builds grainflow (Release) and runs the default case: fill, settle and discharge of a small
# silo, with its results and pictures in runs/small_ball. Installs what it needs.
#   bash .ci/main.sh [CASE.json] [grainflow run options]
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/deps.sh run
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target grainflow
case_file=${1:-cases/small_ball.json}
shift || true
./build/grainflow run "$case_file" "$@"
name=$(basename "$case_file" .json)
echo "results: runs/$name/summary.json, runs/$name/pictures/, open runs/$name/vtk/series.pvd in ParaView"
