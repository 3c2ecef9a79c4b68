# Finds Eigen 3.4, preferring a system installation (Debian: libeigen3-dev),
# falling back to the headers of the PyPI wheel cmeel-eigen (a build requirement
# of the Python package), so `pip install .` works without any system Eigen.
if(TARGET Eigen3::Eigen)
  return()
endif()
find_package(Eigen3 3.4 CONFIG QUIET)
if(NOT Eigen3_FOUND)
  find_package(Python COMPONENTS Interpreter QUIET)
  if(Python_EXECUTABLE)
    execute_process(COMMAND ${Python_EXECUTABLE} -m cmeel cmake
      OUTPUT_VARIABLE _qcdos_cmeel_prefix OUTPUT_STRIP_TRAILING_WHITESPACE
      RESULT_VARIABLE _qcdos_cmeel_result ERROR_QUIET)
    if(_qcdos_cmeel_result EQUAL 0 AND _qcdos_cmeel_prefix)
      list(APPEND CMAKE_PREFIX_PATH ${_qcdos_cmeel_prefix})
    endif()
  endif()
  find_package(Eigen3 3.4 CONFIG REQUIRED)
  message(STATUS "qcdos: Eigen ${Eigen3_VERSION} from cmeel-eigen (${_qcdos_cmeel_prefix})")
else()
  message(STATUS "qcdos: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")
endif()
