#!/usr/bin/env bash
# Coverage-guided fuzzing of the firmware's untrusted inputs (docs/reliability.md,
# "Coverage-guided fuzzing"): builds the libFuzzer targets of cpp/fuzz with
# Clang (ASan + UBSan) and runs each for a bounded number of executions,
# starting from the seed corpus in cpp/fuzz/corpus/<target>.
#
#   scripts/fuzz.sh [--runs N] [--jobs J] [--stats FILE] [--coverage] [target...]
#   scripts/fuzz.sh --make-corpus     rewrite cpp/fuzz/corpus/ from valid packets
#
# --runs N    executions per target (default 1000000, QCDOS_FUZZ_RUNS)
# --jobs J    targets fuzzed at once (default 2, QCDOS_JOBS)
# --stats F   append "target runs wall-seconds cpu-seconds cov ft corpus" lines to F
# --coverage  afterwards, replay each target's final corpus through a
#             coverage-instrumented build and print llvm-cov's line/branch
#             report for the firmware files it exercises (needs llvm-cov and
#             llvm-profdata of the same version as clang)
#
# The repository's corpus is only read: new inputs found go to a scratch copy
# under build/fuzz/work. A crash or failed check stops that target; its input
# is copied to cpp/fuzz/regressions/<target>/ (replayed from then on by the
# CTest fuzz_replay_<target>) and the script exits 1.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
runs=${QCDOS_FUZZ_RUNS:-1000000}
jobs=${QCDOS_JOBS:-2}
stats=""
make_corpus=0
coverage=0
targets=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --runs) runs=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --stats) stats=$2; shift 2 ;;
    --make-corpus) make_corpus=1; shift ;;
    --coverage) coverage=1; shift ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all_targets=(decode_packet agent_fixed_float agent_fixed_double agent_dynamic_float agent_dynamic_double capi)
[[ ${#targets[@]} -gt 0 ]] || targets=("${all_targets[@]}")

clangxx=${QCDOS_FUZZ_CXX:-$(command -v clang++ || true)}
clangc=${QCDOS_FUZZ_CC:-$(command -v clang || true)}
if [[ -z "$clangxx" || -z "$clangc" ]]; then
  echo "fuzz.sh: clang/clang++ not found (Debian: apt-get install clang libclang-rt-<version>-dev)" >&2
  exit 2
fi
build=$root/build/fuzz
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$clangxx" \
  -DCMAKE_C_COMPILER="$clangc" -DQCDOS_BUILD_FUZZERS=ON -DQCDOS_BUILD_TESTS=OFF -DQCDOS_BUILD_HOST=OFF \
  -DQCDOS_INSTALL=OFF >"$build.configure.log" 2>&1 || { cat "$build.configure.log"; exit 2; }

if [[ $make_corpus == 1 ]]; then
  cmake --build "$build" --target fuzz_make_corpus -j "$jobs"
  rm -rf cpp/fuzz/corpus
  "$build/cpp/fuzz/fuzz_make_corpus" cpp/fuzz/corpus
  exit 0
fi

cmake --build "$build" -j "$jobs" --target $(printf 'fuzz_%s ' "${targets[@]}")

fuzz_one() {
  local target=$1 work=$build/work/$1
  rm -rf "$work"
  mkdir -p "$work/corpus" "$work/artifacts"
  cp cpp/fuzz/corpus/"$target"/* "$work/corpus/"
  local status=0 TIMEFORMAT='%R %U %S'
  # -print_final_stats: execution count, peak RSS; `cov:`/`ft:` (edges and
  # features covered) are in the last status line. The targets seal CRCs on
  # request (a flag bit), so value profiling is not needed to get past them.
  { time "$build/cpp/fuzz/fuzz_$target" -runs="$runs" -seed=1 -print_final_stats=1 -max_len=128 -timeout=10 \
      -artifact_prefix="$work/artifacts/" "$work/corpus" >"$work/log" 2>&1; } 2>"$work/time" || status=$?
  local seconds cpu cov ft corpus
  seconds=$(awk '{ printf "%.1f", $1 }' "$work/time")
  cpu=$(awk '{ printf "%.1f", $2 + $3 }' "$work/time")
  cov=$(grep -o 'cov: [0-9]*' "$work/log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -o 'ft: [0-9]*' "$work/log" | tail -1 | cut -d' ' -f2)
  corpus=$(grep -o 'corp: [0-9]*' "$work/log" | tail -1 | cut -d' ' -f2)
  local done_runs
  done_runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/log" | grep -o '[0-9]*$' || echo "?")
  if [[ $status != 0 ]]; then
    mkdir -p cpp/fuzz/regressions/"$target"
    for crash in "$work"/artifacts/*; do
      [[ -e $crash ]] && cp "$crash" cpp/fuzz/regressions/"$target"/
    done
    echo "FAILED  $target (exit $status): see $work/log; input(s) copied to cpp/fuzz/regressions/$target/"
    tail -30 "$work/log"
    return 1
  fi
  echo "ok      $target: $done_runs runs in ${seconds}s (CPU ${cpu}s), cov $cov, ft $ft, corpus $corpus"
  if [[ -n $stats ]]; then echo "$target $done_runs $seconds $cpu $cov $ft $corpus" >>"$stats"; fi
}

failed=0
pids=()
names=()
for target in "${targets[@]}"; do
  fuzz_one "$target" &
  pids+=($!)
  names+=("$target")
  while [[ $(jobs -rp | wc -l) -ge $jobs ]]; do sleep 0.5; done
done
for i in "${!pids[@]}"; do
  wait "${pids[$i]}" || failed=1
done
[[ $failed == 0 ]] || exit 1

if [[ $coverage == 1 ]]; then
  clang_major=$("$clangxx" --version | sed -n 's/.*clang version \([0-9]*\).*/\1/p' | head -n 1)
  profdata=$(command -v "llvm-profdata-$clang_major" || command -v llvm-profdata)
  llvmcov=$(command -v "llvm-cov-$clang_major" || command -v llvm-cov)
  cmake --build "$build" -j "$jobs" --target $(printf 'fuzz_cov_%s ' "${targets[@]}")
  for target in "${targets[@]}"; do
    work=$build/work/$target
    rm -f "$work"/*.profraw
    LLVM_PROFILE_FILE="$work/%p.profraw" "$build/cpp/fuzz/fuzz_cov_$target" "$work/corpus" >/dev/null
    "$profdata" merge -sparse "$work"/*.profraw -o "$work/cov.profdata"
    case $target in
      decode_packet) files=(cpp/include/qcdos/packet.hpp cpp/include/qcdos/crc16.hpp) ;;
      capi) files=("$build/capi/qcdos_agent_c.cpp" cpp/include/qcdos/agent.hpp cpp/include/qcdos/packet.hpp) ;;
      *) files=(cpp/include/qcdos/agent.hpp cpp/include/qcdos/packet.hpp) ;;
    esac
    echo "== coverage of $target (corpus of $(ls "$work/corpus" | wc -l) inputs)"
    "$llvmcov" report "$build/cpp/fuzz/fuzz_cov_$target" -instr-profile="$work/cov.profdata" "${files[@]}" |
      sed "s|$root/||; s|$build/|build/fuzz/|"
  done
fi
