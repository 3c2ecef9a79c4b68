#!/usr/bin/env bash
# The project's test command (README.md): the C++ tests under
# AddressSanitizer + UndefinedBehaviorSanitizer (CTest, including the
# Cortex-M4F/QEMU golden-vector test when the cross tools are installed),
# then the docs (Sphinx: the pages and the API reference from the docstrings of
# the installed package, warnings as errors), then the Python suite (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${QCDOS_JOBS:-2}
cmake -S . -B build/ctest -DQCDOS_BUILD_TESTS=ON -DQCDOS_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
cmake --build build/ctest -j "$jobs"
ctest --test-dir build/ctest --output-on-failure -j "$jobs"
python=$(command -v python || command -v python3)
"$python" -m sphinx -E -W --keep-going -q -b html docs build/docs
"$python" -m pytest
