#!/usr/bin/env bash
# The project's test command (README.md): the C++ tests under
# AddressSanitizer + UndefinedBehaviorSanitizer (CTest, including the
# Cortex-M4F/QEMU golden-vector test when the cross tools are installed), the
# C++ tests again optimised (-O2, no sanitizers: the code users ship), a
# bounded coverage-guided fuzzing run (scripts/fuzz.sh, needs Clang), the docs
# (Sphinx: the pages and the API reference from the docstrings of the installed
# package, warnings as errors), then the Python suite (pytest) against the
# installed package.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${QCDOS_JOBS:-2}
cmake -S . -B build/ctest -DQCDOS_BUILD_TESTS=ON -DQCDOS_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
cmake --build build/ctest -j "$jobs"
ctest --test-dir build/ctest --output-on-failure -j "$jobs"
# Optimised: the tests whose result depends on the build flags (the packaging,
# Eigen-fallback, README-program and MCU tests ran above and do not).
cmake -S . -B build/release -DQCDOS_BUILD_TESTS=ON -DQCDOS_SANITIZE=OFF -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS_RELEASE="-O2 -DNDEBUG" -DCMAKE_C_FLAGS_RELEASE="-O2 -DNDEBUG"
cmake --build build/release -j "$jobs"
ctest --test-dir build/release --output-on-failure -j "$jobs" -E "^(consumer_|eigen_fallback|mcu_|readme_cpp_snippet)"
if command -v clang++ >/dev/null && command -v clang >/dev/null; then
  bash scripts/fuzz.sh --jobs "$jobs"
else
  echo "SKIPPED: coverage-guided fuzzing needs clang/clang++ (apt-get install clang libclang-rt-<version>-dev)"
fi
python=$(command -v python || command -v python3)
"$python" -m sphinx -E -W --keep-going -q -b html docs build/docs
"$python" -m pytest
