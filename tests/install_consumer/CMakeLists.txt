# SPDX-License-Identifier: MIT
# Builds examples/minimal.c against an installed libsph via find_package,
# once with the shared and once with the static library, and
# box2d_consumer.cpp with libsph::box2d when SPH_CONSUMER_BOX2D is on.
cmake_minimum_required(VERSION 3.16)
project(libsph_consumer C)
option(SPH_CONSUMER_BOX2D "Build the Box2D consumer too" OFF)
find_package(libsph REQUIRED)
add_executable(minimal_shared ${SPH_EXAMPLES_DIR}/minimal.c)
target_link_libraries(minimal_shared PRIVATE libsph::sph)
add_executable(minimal_static ${SPH_EXAMPLES_DIR}/minimal.c)
target_link_libraries(minimal_static PRIVATE libsph::sph_static)
if(SPH_CONSUMER_BOX2D)
  enable_language(CXX)
  if(NOT TARGET libsph::box2d)
    message(FATAL_ERROR "libsph::box2d is missing from the installed package")
  endif()
  add_executable(box2d_consumer box2d_consumer.cpp)
  set_target_properties(box2d_consumer PROPERTIES CXX_STANDARD 14)
  target_link_libraries(box2d_consumer PRIVATE libsph::box2d)
endif()
