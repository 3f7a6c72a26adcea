# SPDX-License-Identifier: MIT
# The one list of sources; the Makefile includes it and CMakeLists.txt parses it.
SPH_SOURCES = \
	src/sph_alloc.c \
	src/sph_backend.c \
	src/sph_body.c \
	src/sph_body_passes.c \
	src/sph_body_shapes.c \
	src/sph_boundary.c \
	src/sph_def.c \
	src/sph_dfsph.c \
	src/sph_grid.c \
	src/sph_log.c \
	src/sph_particles.c \
	src/sph_particle_data.c \
	src/sph_emitter.c \
	src/sph_query.c \
	src/sph_contacts.c \
	src/sph_neighbors.c \
	src/sph_passes_scalar.c \
	src/sph_passes_surface.c \
	src/sph_pbf.c \
	src/sph_pbf_budget.c \
	src/sph_pbf_coarse.c \
	src/sph_pipeline.c \
	src/sph_recover.c \
	src/sph_snapshot.c \
	src/sph_state.c \
	src/sph_simd_passes.c \
	src/sph_simd_surface.c \
	src/sph_simd_pbf.c \
	src/sph_simd_pbf_step.c \
	src/sph_simd_dfsph.c \
	src/sph_status.c \
	src/sph_step.c \
	src/sph_tasks.c \
	src/sph_timer.c \
	src/sph_timestep.c \
	src/sph_world.c \
	src/sph_xsph.c

# The OpenCL backend (make OPENCL=0 / CMake SPH_OPENCL=OFF leaves these out).
SPH_OPENCL_SOURCES = \
	src/sph_opencl.c \
	src/sph_opencl_commands.c \
	src/sph_opencl_device.c \
	src/sph_opencl_dfsph.c \
	src/sph_opencl_integrate.c \
	src/sph_opencl_kernels.c \
	src/sph_opencl_passes.c \
	src/sph_opencl_pbf.c \
	src/sph_opencl_program.c \
	src/sph_opencl_sync.c

# OpenCL C kernels, in program order; cl/embed.sh turns src/sph_formulas.h and
# these into build/.../sph_cl_embed.c.
SPH_CL_SOURCES = \
	cl/sph_common.cl \
	cl/sph_scan.cl \
	cl/sph_sort.cl \
	cl/sph_density.cl \
	cl/sph_viscosity.cl \
	cl/sph_pressure.cl \
	cl/sph_surface_tension.cl \
	cl/sph_adhesion.cl \
	cl/sph_bodies.cl \
	cl/sph_dfsph.cl \
	cl/sph_pbf.cl \
	cl/sph_integrate.cl \
	cl/sph_reduce.cl \
	cl/sph_debug.cl

# The files that include src/sph_simd_wide.h: only they get the instruction
# set flags of the SIMD build (the rest of the library stays baseline).
SPH_SIMD_SOURCES = \
	src/sph_neighbors.c \
	src/sph_simd_passes.c \
	src/sph_simd_surface.c \
	src/sph_simd_pbf.c \
	src/sph_simd_dfsph.c

# cmocka test programs, one per concern: tests/<name>.c
SPH_TESTS = \
	test_kernels \
	test_grid \
	test_tasks \
	test_api \
	test_conservation \
	test_hydrostatic \
	test_dam_break \
	test_alloc \
	test_snapshot \
	test_stability \
	test_recover \
	test_solver \
	test_pbf \
	test_wall_walk \
	test_surface_tension \
	test_pareto \
	test_opencl \
	test_opencl_pbf \
	test_simd \
	test_bodies \
	test_periodic \
	test_viscous_flows \
	test_game \
	test_game_queries \
	test_render

# test_render and examples/render_osmesa.c need OSMesa and libpng (test_render_sdl
# and examples/sdl_fluid.c SDL2 and GL, built only where found); the Makefile
# and CMakeLists.txt give them their own rules (render_osmesa is not in
# SPH_EXAMPLES because that rule links only the library).

# example programs: examples/<name>.c
SPH_EXAMPLES = \
	minimal \
	game_loop \
	dam_break
