# SPDX-License-Identifier: MIT
# Builds examples/minimal.c against an installed libsph via find_package.
cmake_minimum_required(VERSION 3.16)
project(libsph_consumer C)
find_package(libsph REQUIRED)
add_executable(minimal_installed ${SPH_MINIMAL_SOURCE})
target_link_libraries(minimal_installed PRIVATE libsph::sph)
