#!/bin/sh
# Builds an Arduino sketch that uses the Pixy2 Arduino library into a host program that runs
# against pixytrack (`controller.kind = "pixy2"`).
#
#   examples/arduino/build.sh SKETCH.ino OUTPUT [PIXY2_LIBRARY_DIR]
#
# The Pixy2 library (the folder with TPixy2.h, Pixy2Line.h, ...) is not shipped with
# pixytrack (it is GPL): fetch it from the Pixy2 sources and give its folder as the third
# argument or in PIXY2_ARDUINO_LIB. CXX picks the compiler (default c++); CXXFLAGS adds flags
# (e.g. -DUSE_LINK2SIM for the example's other link).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
sketch=${1:?usage: build.sh SKETCH.ino OUTPUT [PIXY2_LIBRARY_DIR]}
out=${2:?usage: build.sh SKETCH.ino OUTPUT [PIXY2_LIBRARY_DIR]}
lib=${3:-${PIXY2_ARDUINO_LIB:-}}
if [ -z "$lib" ] || [ ! -f "$lib/TPixy2.h" ]; then
  echo "build.sh: give the Pixy2 Arduino library's folder (with TPixy2.h) as the third argument or in PIXY2_ARDUINO_LIB" >&2
  exit 2
fi
sketch_dir=$(cd "$(dirname "$sketch")" && pwd)
# The library's own headers come first; shim/fallback only fills in headers it lacks.
# shellcheck disable=SC2086
exec "${CXX:-c++}" -std=c++11 -O2 -w ${CXXFLAGS:-} \
  -I "$here/shim" -I "$lib" -I "$here/shim/fallback" -I "$sketch_dir" \
  -include Arduino.h -x c++ "$sketch" -x none "$here/shim/host.cpp" -o "$out"
