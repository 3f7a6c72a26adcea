# SPDX-License-Identifier: MIT
# find_package(libsph) config, installed by both `make install` and CMake's
# install(): gives the imported target libsph::sph (the shared library),
# located relative to this file so the install prefix can move.
get_filename_component(_libsph_prefix "${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
if(NOT TARGET libsph::sph)
  add_library(libsph::sph SHARED IMPORTED)
  set_target_properties(libsph::sph PROPERTIES
    IMPORTED_LOCATION "${_libsph_prefix}/lib/libsph.so"
    INTERFACE_INCLUDE_DIRECTORIES "${_libsph_prefix}/include"
    INTERFACE_LINK_LIBRARIES "m")
endif()
if(NOT TARGET libsph::sph_static)
  add_library(libsph::sph_static STATIC IMPORTED)
  set_target_properties(libsph::sph_static PROPERTIES
    IMPORTED_LOCATION "${_libsph_prefix}/lib/libsph.a"
    INTERFACE_INCLUDE_DIRECTORIES "${_libsph_prefix}/include"
    INTERFACE_LINK_LIBRARIES "m")
endif()
unset(_libsph_prefix)
set(libsph_FOUND TRUE)
