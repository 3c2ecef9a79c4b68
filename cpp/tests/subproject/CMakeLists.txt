# A parent project that vendors qcdos as a subdirectory (e.g. a git submodule).
cmake_minimum_required(VERSION 3.18)
project(qcdos_parent LANGUAGES CXX)
add_subdirectory(${QCDOS_SOURCE_DIR} qcdos)
add_executable(consumer ${CMAKE_CURRENT_SOURCE_DIR}/../consumer/main.cpp)
target_link_libraries(consumer PRIVATE qcdos::qcdos)
if(QCDOS_BUILD_TESTS)
  message(FATAL_ERROR "qcdos tests must default to OFF as a subproject")
endif()
