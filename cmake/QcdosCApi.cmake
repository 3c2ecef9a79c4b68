# C APIs for other agent sizes, generated from cpp/capi/qcdos_c_api.{h,cpp}.in.
#
#   qcdos_add_c_api(TARGET <name> PREFIX <c_prefix_>
#                   SCALAR float|double STATES <n> INPUTS <w> OUTPUTS <v> MAX_NEIGHBOURS <N>
#                   [HEADER_NAME <file.h>]          # default: <c_prefix_>agent_c.h
#                   [MODEL_STORAGE_BYTES <bytes>] [AGENT_STORAGE_BYTES <bytes>]
#                   [OUTPUT_DIR <dir>])              # default: ${CMAKE_CURRENT_BINARY_DIR}/<name>
#
# creates a STATIC library <name> from the generated source, with the generated
# header's directory as a PUBLIC include directory, linked to qcdos::qcdos (so
# it carries -ffp-contract=off). The C names are <c_prefix_>model,
# <c_prefix_>agent, <c_prefix_>agent_configure, … and the macros
# <C_PREFIX_>C_STATE_SIZE, <C_PREFIX_>AGENT_STORAGE_BYTES, …; `qcdos_status` and
# `qcdos_observer_kind` are shared by all generated APIs, so several can be
# used in one program. The storage sizes default to an upper estimate from the
# sizes (an object that does not fit fails to compile with a static_assert that
# names the option to raise).
#
#   qcdos_generate_c_api(PREFIX … SCALAR … STATES … INPUTS … OUTPUTS … MAX_NEIGHBOURS …
#                        OUTPUT_DIR <dir> [HEADER_NAME …] [MODEL_STORAGE_BYTES …] [AGENT_STORAGE_BYTES …]
#                        [HEADER_VAR <var>] [SOURCE_VAR <var>])
#
# only writes the two files (for builds that compile them themselves, such as
# the cross-compiled examples/firmware) and returns their paths.
include_guard(GLOBAL)

function(qcdos_generate_c_api)
  # Templates: beside this file once installed, in cpp/capi in the source tree.
  # (Looked up here, not at include time: the caller may be another directory
  # scope, e.g. a parent project of add_subdirectory(qcdos).)
  if(EXISTS "${CMAKE_CURRENT_FUNCTION_LIST_DIR}/qcdos_c_api.h.in")
    set(template_dir "${CMAKE_CURRENT_FUNCTION_LIST_DIR}")
  else()
    get_filename_component(template_dir "${CMAKE_CURRENT_FUNCTION_LIST_DIR}/../cpp/capi" ABSOLUTE)
  endif()
  set(one PREFIX SCALAR STATES INPUTS OUTPUTS MAX_NEIGHBOURS HEADER_NAME MODEL_STORAGE_BYTES AGENT_STORAGE_BYTES
          OUTPUT_DIR HEADER_VAR SOURCE_VAR)
  cmake_parse_arguments(PARSE_ARGV 0 arg "" "${one}" "")
  if(arg_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "qcdos_generate_c_api: unknown arguments ${arg_UNPARSED_ARGUMENTS}")
  endif()
  foreach(required PREFIX SCALAR STATES INPUTS OUTPUTS MAX_NEIGHBOURS OUTPUT_DIR)
    if(NOT DEFINED arg_${required} OR "${arg_${required}}" STREQUAL "")
      message(FATAL_ERROR "qcdos_generate_c_api: ${required} is required")
    endif()
  endforeach()
  if(NOT arg_PREFIX MATCHES "^[A-Za-z][A-Za-z0-9_]*_$")
    message(FATAL_ERROR "qcdos_generate_c_api: PREFIX '${arg_PREFIX}' must be a C identifier ending in '_' (e.g. my_)")
  endif()
  if(NOT arg_SCALAR MATCHES "^(float|double)$")
    message(FATAL_ERROR "qcdos_generate_c_api: SCALAR must be float or double, not '${arg_SCALAR}'")
  endif()
  foreach(size STATES INPUTS OUTPUTS MAX_NEIGHBOURS)
    # Fixed sizes only: run-time sizes allocate, which a C API without a heap cannot offer.
    if(NOT arg_${size} MATCHES "^[1-9][0-9]*$" OR arg_${size} GREATER 4096)
      message(FATAL_ERROR "qcdos_generate_c_api: ${size} must be an integer in [1, 4096], not '${arg_${size}}'")
    endif()
  endforeach()
  if(NOT arg_HEADER_NAME)
    set(arg_HEADER_NAME "${arg_PREFIX}agent_c.h")
  endif()
  if(NOT arg_HEADER_NAME MATCHES "^[A-Za-z0-9_.-]+\\.h$")
    message(FATAL_ERROR "qcdos_generate_c_api: HEADER_NAME '${arg_HEADER_NAME}' must be a plain file name ending in .h")
  endif()

  # Upper estimates of sizeof(AgentModel) and sizeof(Agent) plus the 12-byte
  # trailer, from their members (scalars s bytes, indices 4, Eigen members
  # padded to 16 on SIMD hosts), rounded up to 16. The static_asserts in the
  # generated source are the check.
  if(arg_SCALAR STREQUAL "float")
    set(s 4)
  else()
    set(s 8)
  endif()
  set(n ${arg_STATES})
  set(w ${arg_INPUTS})
  set(v ${arg_OUTPUTS})
  set(N ${arg_MAX_NEIGHBOURS})
  if(NOT arg_MODEL_STORAGE_BYTES)
    math(EXPR arg_MODEL_STORAGE_BYTES "((${s} * (${n} * ${n} + 2 * ${n} * ${w} + 2 * ${v} * ${n} + 8) + 16 + 16 * 5 + 12 + 15) / 16) * 16")
  endif()
  if(NOT arg_AGENT_STORAGE_BYTES)
    math(EXPR arg_AGENT_STORAGE_BYTES
         "((${N} * (${n} * (${s} + 4) + 2 * ${s} + 64) + ${s} * (4 * ${n} + 2 * ${v} + ${w} + 5) + 4 * ${n} + 160 + 16 * 8 + 12 + 15) / 16) * 16")
  endif()
  foreach(bytes MODEL_STORAGE_BYTES AGENT_STORAGE_BYTES)
    if(NOT arg_${bytes} MATCHES "^[1-9][0-9]*$")
      message(FATAL_ERROR "qcdos_generate_c_api: ${bytes} must be a positive integer, not '${arg_${bytes}}'")
    endif()
  endforeach()

  set(QCDOS_CAPI_PREFIX ${arg_PREFIX})
  string(TOUPPER "${arg_PREFIX}" QCDOS_CAPI_UPPER)
  set(QCDOS_CAPI_SCALAR ${arg_SCALAR})
  set(QCDOS_CAPI_STATES ${n})
  set(QCDOS_CAPI_INPUTS ${w})
  set(QCDOS_CAPI_OUTPUTS ${v})
  set(QCDOS_CAPI_MAX_NEIGHBOURS ${N})
  set(QCDOS_CAPI_MODEL_STORAGE_BYTES ${arg_MODEL_STORAGE_BYTES})
  set(QCDOS_CAPI_AGENT_STORAGE_BYTES ${arg_AGENT_STORAGE_BYTES})
  set(QCDOS_CAPI_HEADER_NAME ${arg_HEADER_NAME})
  string(MAKE_C_IDENTIFIER "${arg_HEADER_NAME}" guard)
  string(TOUPPER "${guard}" QCDOS_CAPI_GUARD)
  get_filename_component(stem "${arg_HEADER_NAME}" NAME_WE)
  set(header "${arg_OUTPUT_DIR}/${arg_HEADER_NAME}")
  set(source "${arg_OUTPUT_DIR}/${stem}.cpp")
  configure_file("${template_dir}/qcdos_c_api.h.in" "${header}" @ONLY)
  configure_file("${template_dir}/qcdos_c_api.cpp.in" "${source}" @ONLY)
  if(arg_HEADER_VAR)
    set(${arg_HEADER_VAR} "${header}" PARENT_SCOPE)
  endif()
  if(arg_SOURCE_VAR)
    set(${arg_SOURCE_VAR} "${source}" PARENT_SCOPE)
  endif()
endfunction()

function(qcdos_add_c_api)
  set(one TARGET PREFIX SCALAR STATES INPUTS OUTPUTS MAX_NEIGHBOURS HEADER_NAME MODEL_STORAGE_BYTES
          AGENT_STORAGE_BYTES OUTPUT_DIR)
  cmake_parse_arguments(PARSE_ARGV 0 arg "" "${one}" "")
  if(arg_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "qcdos_add_c_api: unknown arguments ${arg_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT arg_TARGET)
    message(FATAL_ERROR "qcdos_add_c_api: TARGET is required")
  endif()
  if(NOT TARGET qcdos::qcdos)
    message(FATAL_ERROR "qcdos_add_c_api: the target qcdos::qcdos is missing (find_package(qcdos) first)")
  endif()
  if(NOT arg_OUTPUT_DIR)
    set(arg_OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}/${arg_TARGET}")
  endif()
  set(forward)
  foreach(key PREFIX SCALAR STATES INPUTS OUTPUTS MAX_NEIGHBOURS HEADER_NAME MODEL_STORAGE_BYTES AGENT_STORAGE_BYTES)
    if(DEFINED arg_${key})
      list(APPEND forward ${key} ${arg_${key}})
    endif()
  endforeach()
  qcdos_generate_c_api(${forward} OUTPUT_DIR "${arg_OUTPUT_DIR}" HEADER_VAR header SOURCE_VAR source)
  add_library(${arg_TARGET} STATIC "${source}" "${header}")
  target_include_directories(${arg_TARGET} PUBLIC "$<BUILD_INTERFACE:${arg_OUTPUT_DIR}>")
  target_link_libraries(${arg_TARGET} PRIVATE qcdos::qcdos)
  # C callers need no C++ flags, but the library's own TU must round as the
  # firmware does: -ffp-contract=off comes with qcdos::qcdos (PRIVATE is enough).
  target_compile_features(${arg_TARGET} PRIVATE cxx_std_17)
endfunction()
