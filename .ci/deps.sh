#!/usr/bin/env bash
# Installs the Debian packages grainflow needs, only those that are missing.
#   deps.sh build    compiler, CMake, Eigen, nlohmann-json, fmt, Catch2 v2, cairo
#   deps.sh test     build + python3-vtk9 and matplotlib (the VTK round-trip test, the plots)
#   deps.sh run      build + matplotlib (the plots of a run)
set -euo pipefail
what=${1:-build}
packages=(g++ cmake ninja-build pkg-config libeigen3-dev nlohmann-json3-dev libfmt-dev catch2
          libcairo2-dev)
case "$what" in
  build) ;;
  test) packages+=(python3-vtk9 python3-matplotlib python3-numpy) ;;
  run) packages+=(python3-matplotlib python3-numpy) ;;
  *) echo "deps.sh: unknown set '$what' (build, test, run)" >&2; exit 2 ;;
esac
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -ne 0 ] && sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
fi
