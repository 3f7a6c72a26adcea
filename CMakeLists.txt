# libsph: CMake build. The source, test and example lists come from
# sources.mk, which the plain Makefile includes too.
cmake_minimum_required(VERSION 3.16)
project(libsph VERSION 0.1.0 LANGUAGES C)

option(SPH_BUILD_TESTS "Build the cmocka tests" ON)
option(SPH_BUILD_EXAMPLES "Build the examples" ON)
option(SPH_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(SPH_OPENCL "Build the OpenCL backend (needs an OpenCL loader and headers)" ON)

# Parse a make variable (one name per line, backslash continued) from sources.mk.
function(sph_read_make_list var out)
  file(READ "${CMAKE_CURRENT_SOURCE_DIR}/sources.mk" text)
  string(REGEX MATCH "${var} =([^\n]*\\\\\n)*[^\n]*" block "${text}")
  string(REGEX REPLACE "${var} =" "" block "${block}")
  string(REGEX REPLACE "[\\\\\n\t ]+" ";" block "${block}")
  list(FILTER block EXCLUDE REGEX "^$")
  set(${out} ${block} PARENT_SCOPE)
endfunction()

# re-run the configure step when the lists change
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sources.mk)
sph_read_make_list(SPH_SOURCES sph_sources)
sph_read_make_list(SPH_TESTS sph_tests)
sph_read_make_list(SPH_EXAMPLES sph_examples)
sph_read_make_list(SPH_OPENCL_SOURCES sph_opencl_sources)
sph_read_make_list(SPH_CL_SOURCES sph_cl_sources)

# The OpenCL backend: the kernels are embedded by cl/embed.sh, the same
# script the Makefile runs.
set(sph_cl_defs "")
if(SPH_OPENCL)
  find_package(OpenCL)
  if(OpenCL_FOUND)
    set(sph_cl_embed ${CMAKE_CURRENT_BINARY_DIR}/gen/sph_cl_embed.c)
    set(sph_cl_inputs "")
    foreach(f ${sph_cl_sources})
      list(APPEND sph_cl_inputs ${CMAKE_CURRENT_SOURCE_DIR}/${f})
    endforeach()
    add_custom_command(OUTPUT ${sph_cl_embed}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/gen
      COMMAND sh cl/embed.sh ${sph_cl_embed} src/sph_formulas.h ${sph_cl_sources}
      WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
      DEPENDS cl/embed.sh src/sph_formulas.h ${sph_cl_inputs}
      COMMENT "Embedding the OpenCL kernels")
    add_custom_target(sph_cl_embed DEPENDS ${sph_cl_embed}) # one generator run for both libraries
    list(APPEND sph_sources ${sph_opencl_sources} ${sph_cl_embed})
    set(sph_cl_defs SPH_HAVE_OPENCL=1 CL_TARGET_OPENCL_VERSION=120)
  else()
    message(STATUS "libsph: OpenCL not found; SPH_BACKEND_OPENCL is left out (install ocl-icd-opencl-dev)")
  endif()
endif()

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
  target_compile_definitions(sph_${k} PRIVATE SPH_BUILD_SHARED PUBLIC ${sph_cl_defs})
  if(sph_cl_defs)
    target_link_libraries(sph_${k} PUBLIC OpenCL::OpenCL)
    add_dependencies(sph_${k} sph_cl_embed)
  endif()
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

# The offscreen renderer (and its test) need OSMesa and libpng; built only
# when both are found.
find_package(PNG QUIET)
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(OSMESA QUIET osmesa)
endif()
set(sph_render OFF)
if(SPH_BUILD_EXAMPLES AND PNG_FOUND AND OSMESA_FOUND)
  set(sph_render ON)
  add_executable(render_osmesa examples/render_osmesa.c)
  target_compile_options(render_osmesa PRIVATE ${sph_warn} ${OSMESA_CFLAGS_OTHER} ${sph_san})
  target_include_directories(render_osmesa PRIVATE ${OSMESA_INCLUDE_DIRS})
  target_link_directories(render_osmesa PRIVATE ${OSMESA_LIBRARY_DIRS})
  target_link_libraries(render_osmesa PRIVATE sph_static ${OSMESA_LIBRARIES} PNG::PNG)
else()
  message(STATUS "libsph: OSMesa or libpng not found; render_osmesa and test_render are skipped")
endif()
list(REMOVE_ITEM sph_tests test_render)

if(SPH_BUILD_TESTS)
  enable_testing()
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(CMOCKA REQUIRED cmocka)
  foreach(t ${sph_tests})
    add_executable(${t} tests/${t}.c)
    target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMOCKA_INCLUDE_DIRS})
    target_compile_options(${t} PRIVATE ${sph_warn} -ffp-contract=off ${sph_san})
    target_link_libraries(${t} PRIVATE sph_static ${CMOCKA_LIBRARIES})
    target_compile_definitions(${t} PRIVATE SPH_TEST_CL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/cl")
    add_test(NAME ${t} COMMAND ${t})
  endforeach()
  if(sph_render)
    add_executable(test_render tests/test_render.c)
    target_include_directories(test_render PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMOCKA_INCLUDE_DIRS})
    target_compile_options(test_render PRIVATE ${sph_warn} -ffp-contract=off ${sph_san})
    target_compile_definitions(test_render PRIVATE RENDER_BIN="$<TARGET_FILE:render_osmesa>")
    target_link_libraries(test_render PRIVATE sph_static ${CMOCKA_LIBRARIES} PNG::PNG)
    add_dependencies(test_render render_osmesa)
    add_test(NAME test_render COMMAND test_render)
  endif()
endif()

# install(): the same layout as `make install`, and the same package files.
include(GNUInstallDirs)
install(TARGETS sph_static sph_shared ARCHIVE DESTINATION lib LIBRARY DESTINATION lib)
install(FILES include/sph.h DESTINATION include)
install(FILES cmake/libsphConfig.cmake DESTINATION lib/cmake/libsph)
set(PREFIX "${CMAKE_INSTALL_PREFIX}")
set(VERSION "${PROJECT_VERSION}")
configure_file(cmake/libsph.pc.in "${CMAKE_CURRENT_BINARY_DIR}/libsph.pc" @ONLY)
install(CODE "
  file(READ \"${CMAKE_CURRENT_BINARY_DIR}/libsph.pc\" pc)
  string(REPLACE \"${CMAKE_INSTALL_PREFIX}\" \"\${CMAKE_INSTALL_PREFIX}\" pc \"\${pc}\")
  file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/pkgconfig/libsph.pc\" \"\${pc}\")")
