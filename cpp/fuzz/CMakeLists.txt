# Fuzz targets (docs/reliability.md, "Coverage-guided fuzzing").
#
# Each target is one LLVMFuzzerTestOneInput. Two builds of it:
#   QCDOS_BUILD_FUZZERS=ON (Clang): fuzz_<target>, a libFuzzer binary with
#     ASan + UBSan (scripts/fuzz.sh runs each for a bounded number of executions);
#   QCDOS_BUILD_TESTS=ON (any compiler): fuzz_replay_<target>, which runs the
#     seed corpus (corpus/<target>) and the saved crash inputs
#     (regressions/<target>) once each, as a CTest.
set(QCDOS_FUZZ_TARGETS decode_packet agent_fixed_float agent_fixed_double agent_dynamic_float
    agent_dynamic_double capi)
set(QCDOS_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

if(QCDOS_BUILD_FUZZERS AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "QCDOS_BUILD_FUZZERS needs Clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ "
                      "(Debian: apt-get install clang libclang-rt-<version>-dev)")
endif()

set(_fuzz_warnings -Wall -Wextra -Werror
    # agent.hpp:212 drops ZoomParameter::update's Status (informational; the
    # guard is sticky). Until that line casts it to void, a warning, not an error.
    -Wno-error=unused-result)

# Sources and definitions of one target.
function(_qcdos_fuzz_sources target out_sources out_definitions)
  set(defs)
  if(target STREQUAL "decode_packet")
    set(src ${QCDOS_FUZZ_DIR}/fuzz_decode_packet.cpp)
  elseif(target MATCHES "^agent_(fixed|dynamic)_(float|double)$")
    set(src ${QCDOS_FUZZ_DIR}/fuzz_agent_receive.cpp)
    set(defs QCDOS_FUZZ_SCALAR=${CMAKE_MATCH_2})
    if(CMAKE_MATCH_1 STREQUAL "dynamic")
      list(APPEND defs QCDOS_FUZZ_RUNTIME_SIZES=1)
    else()
      list(APPEND defs QCDOS_FUZZ_RUNTIME_SIZES=0)
    endif()
  elseif(target STREQUAL "capi")
    set(src ${QCDOS_FUZZ_DIR}/fuzz_capi.cpp ${QCDOS_DEFAULT_CAPI_SOURCE})
  endif()
  set(${out_sources} ${src} PARENT_SCOPE)
  set(${out_definitions} ${defs} PARENT_SCOPE)
endfunction()

function(_qcdos_fuzz_executable name target)
  _qcdos_fuzz_sources(${target} sources definitions)
  add_executable(${name} ${sources} ${ARGN})
  target_link_libraries(${name} PRIVATE qcdos::qcdos)
  target_include_directories(${name} PRIVATE ${QCDOS_FUZZ_DIR} ${PROJECT_SOURCE_DIR}/cpp/tests ${PROJECT_BINARY_DIR}/capi)
  target_compile_definitions(${name} PRIVATE ${definitions})
  target_compile_options(${name} PRIVATE ${_fuzz_warnings} ${QCDOS_FP_FLAGS})
endfunction()

if(QCDOS_BUILD_FUZZERS)
  set(_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1)
  foreach(target IN LISTS QCDOS_FUZZ_TARGETS)
    _qcdos_fuzz_executable(fuzz_${target} ${target})
    target_compile_options(fuzz_${target} PRIVATE ${_fuzz_flags})
    target_link_options(fuzz_${target} PRIVATE ${_fuzz_flags})
    # Source-based coverage of what the fuzzer reached: the replay program
    # built with Clang's instrumentation, run over the final corpus by
    # `scripts/fuzz.sh --coverage` (llvm-profdata + llvm-cov).
    _qcdos_fuzz_executable(fuzz_cov_${target} ${target} ${QCDOS_FUZZ_DIR}/replay_main.cpp)
    target_compile_options(fuzz_cov_${target} PRIVATE -O0 -fprofile-instr-generate -fcoverage-mapping)
    target_link_options(fuzz_cov_${target} PRIVATE -fprofile-instr-generate)
    set_target_properties(fuzz_cov_${target} PROPERTIES EXCLUDE_FROM_ALL ON)
  endforeach()
endif()

if(QCDOS_BUILD_TESTS)
  foreach(target IN LISTS QCDOS_FUZZ_TARGETS)
    _qcdos_fuzz_executable(fuzz_replay_${target} ${target} ${QCDOS_FUZZ_DIR}/replay_main.cpp)
    if(QCDOS_SANITIZE)
      set(_san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
      target_compile_options(fuzz_replay_${target} PRIVATE ${_san})
      target_link_options(fuzz_replay_${target} PRIVATE ${_san})
    endif()
    add_test(NAME fuzz_replay_${target}
      COMMAND fuzz_replay_${target} ${QCDOS_FUZZ_DIR}/corpus/${target} ${QCDOS_FUZZ_DIR}/regressions/${target})
  endforeach()
endif()

# The seed-corpus generator (scripts/fuzz.sh --make-corpus).
add_executable(fuzz_make_corpus make_corpus.cpp)
target_link_libraries(fuzz_make_corpus PRIVATE qcdos::qcdos)
target_include_directories(fuzz_make_corpus PRIVATE ${QCDOS_FUZZ_DIR})
target_compile_options(fuzz_make_corpus PRIVATE ${_fuzz_warnings} ${QCDOS_FP_FLAGS})
set_target_properties(fuzz_make_corpus PROPERTIES EXCLUDE_FROM_ALL ON)
