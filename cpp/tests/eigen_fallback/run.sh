#!/usr/bin/env bash
# Proves the fallback of cmake/QcdosFindEigen.cmake: with the system prefix
# hidden from find_package (CMAKE_IGNORE_PREFIX_PATH=/usr, i.e. a machine without
# libeigen3-dev), Eigen 3.4 comes from the PyPI wheel cmeel-eigen and a program
# stepping an Agent still builds and runs.
#
#   run.sh <source dir> <work dir> <python> <cmake>
#
# <python> is the interpreter the calling CMake found (Python_EXECUTABLE); exit
# 77 (CTest: skipped, SKIP_RETURN_CODE) when it is empty or lacks cmeel-eigen.
set -euo pipefail
src=$1
work=$2
python=${3:-}
cmake=${4:-cmake}
if [[ -z "$python" ]]; then
  echo "SKIPPED: CMake found no Python interpreter"
  exit 77
fi
if ! "$python" -m cmeel cmake >/dev/null 2>&1; then
  echo "SKIPPED: cmeel-eigen is not installed for $python (pip install cmeel-eigen)"
  exit 77
fi
rm -rf "$work"
mkdir -p "$work"
"$cmake" -S "$src/cpp/tests/subproject" -B "$work/build" -DQCDOS_SOURCE_DIR="$src" \
  -DCMAKE_IGNORE_PREFIX_PATH=/usr -DPython_EXECUTABLE="$python" >"$work/configure.log" 2>&1 || {
  cat "$work/configure.log"; exit 1; }
if ! grep -q "qcdos: Eigen 3.4.* from cmeel-eigen" "$work/configure.log"; then
  cat "$work/configure.log"
  echo "FAILED: Eigen was not taken from cmeel-eigen"
  exit 1
fi
grep "qcdos: Eigen" "$work/configure.log"
"$cmake" --build "$work/build" --target consumer >"$work/build.log" 2>&1 || { cat "$work/build.log"; exit 1; }
"$work/build/consumer"
