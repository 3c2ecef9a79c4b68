# The README's C++ section, followed as a user would: install qcdos into a fresh
# prefix, write the README's CMakeLists.txt and main.cpp (extracted from
# README.md, not copied), configure with find_package(qcdos), build, run, and
# compare the program's output with the line the README says it prints.
#
# -DQCDOS_SOURCE_DIR=<repo> -DWORK_DIR=<scratch> [-DEigen3_DIR=<dir>]

# The first fenced block of LANG after the README's "## C++" heading.
function(readme_block text lang out)
  string(FIND "${text}" "## C++" section)
  if(section EQUAL -1)
    message(FATAL_ERROR "README.md has no '## C++' section")
  endif()
  string(SUBSTRING "${text}" ${section} -1 rest)
  set(fence "```${lang}\n")
  string(FIND "${rest}" "${fence}" start)
  if(start EQUAL -1)
    message(FATAL_ERROR "README.md's C++ section has no ${lang} block")
  endif()
  string(LENGTH "${fence}" fence_length)
  math(EXPR start "${start} + ${fence_length}")
  string(SUBSTRING "${rest}" ${start} -1 rest)
  string(FIND "${rest}" "```" stop)
  string(SUBSTRING "${rest}" 0 ${stop} block)
  set(${out} "${block}" PARENT_SCOPE)
endfunction()

file(READ ${QCDOS_SOURCE_DIR}/README.md readme)
readme_block("${readme}" cmake cmakelists)
readme_block("${readme}" cpp main_cpp)
readme_block("${readme}" text expected)
string(STRIP "${expected}" expected)

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
file(WRITE ${WORK_DIR}/my_firmware/CMakeLists.txt "${cmakelists}")
file(WRITE ${WORK_DIR}/my_firmware/main.cpp "${main_cpp}")

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

set(eigen_hint)
if(Eigen3_DIR)
  set(eigen_hint -DEigen3_DIR=${Eigen3_DIR})
endif()
# README: cmake -S . -B build/install -DQCDOS_BUILD_TESTS=OFF; cmake --install build/install --prefix ...
run("configure qcdos" ${CMAKE_COMMAND} -S ${QCDOS_SOURCE_DIR} -B ${WORK_DIR}/qcdos-build -DQCDOS_BUILD_TESTS=OFF
    ${eigen_hint})
run("install qcdos" ${CMAKE_COMMAND} --install ${WORK_DIR}/qcdos-build --prefix ${prefix})
# README: cmake -S my_firmware -B my_firmware/build -DCMAKE_PREFIX_PATH=...; cmake --build ...
run("configure my_firmware" ${CMAKE_COMMAND} -S ${WORK_DIR}/my_firmware -B ${WORK_DIR}/my_firmware/build
    -DCMAKE_PREFIX_PATH=${prefix} ${eigen_hint})
run("build my_firmware" ${CMAKE_COMMAND} --build ${WORK_DIR}/my_firmware/build)
run("my_firmware" ${WORK_DIR}/my_firmware/build/my_firmware)
string(STRIP "${last_output}" printed)
if(NOT printed STREQUAL expected)
  message(FATAL_ERROR "my_firmware printed\n  ${printed}\nbut README.md says\n  ${expected}")
endif()
message(STATUS "README C++ snippet: ${printed}")
