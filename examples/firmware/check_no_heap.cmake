# cmake -DNM=<arm-none-eabi-nm> -DELF=<file.elf> -P check_no_heap.cmake
# Fails when the ELF defines or references heap allocation.
execute_process(COMMAND ${NM} ${ELF} OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${NM} ${ELF} failed (${rc})")
endif()
foreach(sym malloc _malloc_r calloc realloc free _free_r _Znwj _Znaj _ZdlPv _ZdaPv __cxa_allocate_exception)
  string(REGEX MATCH "[ \t][TtWwU][ \t]+${sym}\n" hit "${syms}")
  if(hit)
    message(FATAL_ERROR "heap symbol '${sym}' linked into ${ELF}: the firmware must not allocate")
  endif()
endforeach()
message(STATUS "no heap symbols in ${ELF}")
