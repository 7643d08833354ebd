#!/usr/bin/env bash
# Regenerates every picture the README shows, from a run of the default case:
#   bash .ci/main.sh                      # runs cases/small_ball.json into runs/small_ball
#   bash cases/pictures/update.sh [RUN_DIR] [STUDY_PLOT]
# copies RUN_DIR/pictures/{static_pack, force_chains, discharge_01s, pressure_monitor_points,
# static_pressure_profile, wall_load}.png (RUN_DIR: runs/small_ball) here. STUDY_PLOT, if given,
# is bench/fill_study.py's static-profile plot of the fill study (bench/RESULTS.md, section 2),
# copied as fill_study_static_profiles.png.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
run=${1:-runs/small_ball}
for name in static_pack force_chains discharge_01s pressure_monitor_points \
            static_pressure_profile wall_load; do
  src="$run/pictures/$name.png"
  [ -f "$src" ] || { echo "update.sh: $src not found (run the case with pictures first)" >&2; exit 2; }
  cp "$src" "$here/$name.png"
done
if [ $# -ge 2 ]; then cp "$2" "$here/fill_study_static_profiles.png"; fi
echo "update.sh: the README's pictures now come from $run"
