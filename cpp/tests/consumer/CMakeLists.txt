# A separate project that uses an installed qcdos through find_package.
cmake_minimum_required(VERSION 3.18)
project(qcdos_consumer LANGUAGES CXX)
find_package(qcdos 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE qcdos::qcdos)
