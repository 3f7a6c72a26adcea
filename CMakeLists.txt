# libsph: CMake build. The source, test and example lists come from
# sources.mk, which the plain Makefile includes too.
cmake_minimum_required(VERSION 3.16)
project(libsph VERSION 0.1.0 LANGUAGES C)

option(SPH_BUILD_TESTS "Build the cmocka tests" ON)
option(SPH_BUILD_EXAMPLES "Build the examples" ON)
option(SPH_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

# Parse a make variable (one name per line, backslash continued) from sources.mk.
function(sph_read_make_list var out)
  file(READ "${CMAKE_CURRENT_SOURCE_DIR}/sources.mk" text)
  string(REGEX MATCH "${var} =([^\n]*\\\\\n)*[^\n]*" block "${text}")
  string(REGEX REPLACE "${var} =" "" block "${block}")
  string(REGEX REPLACE "[\\\\\n\t ]+" ";" block "${block}")
  list(FILTER block EXCLUDE REGEX "^$")
  set(${out} ${block} PARENT_SCOPE)
endfunction()

sph_read_make_list(SPH_SOURCES sph_sources)
sph_read_make_list(SPH_TESTS sph_tests)
sph_read_make_list(SPH_EXAMPLES sph_examples)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(sph_warn -Wall -Wextra -Werror)
set(sph_san "")
if(SPH_SANITIZE)
  set(sph_san -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
endif()

find_library(MATH_LIB m)

foreach(kind STATIC SHARED)
  string(TOLOWER ${kind} k)
  add_library(sph_${k} ${kind} ${sph_sources})
  set_target_properties(sph_${k} PROPERTIES OUTPUT_NAME sph POSITION_INDEPENDENT_CODE ON
                        C_VISIBILITY_PRESET hidden)
  target_include_directories(sph_${k} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_definitions(sph_${k} PRIVATE SPH_BUILD_SHARED)
  target_compile_options(sph_${k} PRIVATE ${sph_warn} -pedantic -ffp-contract=off ${sph_san})
  target_link_options(sph_${k} PUBLIC ${sph_san})
  if(MATH_LIB)
    target_link_libraries(sph_${k} PUBLIC ${MATH_LIB})
  endif()
endforeach()

if(SPH_BUILD_EXAMPLES)
  foreach(ex ${sph_examples})
    add_executable(${ex} examples/${ex}.c)
    target_compile_options(${ex} PRIVATE ${sph_warn} ${sph_san})
    target_link_libraries(${ex} PRIVATE sph_static)
  endforeach()
endif()

if(SPH_BUILD_TESTS)
  enable_testing()
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CMOCKA REQUIRED cmocka)
  foreach(t ${sph_tests})
    add_executable(${t} tests/${t}.c)
    target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMOCKA_INCLUDE_DIRS})
    target_compile_options(${t} PRIVATE ${sph_warn} -ffp-contract=off ${sph_san})
    target_link_libraries(${t} PRIVATE sph_static ${CMOCKA_LIBRARIES})
    add_test(NAME ${t} COMMAND ${t})
  endforeach()
endif()
