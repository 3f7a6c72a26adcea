/* SPDX-License-Identifier: MIT */
/* The README's embedding example: a 2D tank, a block of water, one second. */
#include <stdio.h>
#include "sph.h"

int main(void)
{
    sph_world_def def = sph_world_def_default(); /* 2D, 2 cm spacing, water */
    sph_world *world = NULL;
    if (sph_world_create(&def, &world) != SPH_OK) return 1;

    float tank_min[3] = {0, 0, 0}, tank_max[3] = {1.0f, 1.0f, 0};
    float water_min[3] = {0, 0, 0}, water_max[3] = {0.3f, 0.6f, 0};
    sph_world_add_boundary_box(world, tank_min, tank_max, 0.05f, SPH_BOX_CLOSED, NULL);
    sph_world_add_box(world, water_min, water_max, NULL, NULL);

    for (int frame = 0; frame < 60; ++frame) sph_world_step(world, 1.0f / 60.0f);

    static float xy[2 * 16384];
    sph_query q = {0};
    q.positions = xy;
    q.capacity = 16384;
    uint32_t n = 0;
    sph_status st = sph_world_query(world, &q, &n);
    printf("%u particles, first at (%.3f, %.3f): %s\n", n, xy[0], xy[1], sph_status_string(st));
    sph_world_destroy(world);
    return st == SPH_OK ? 0 : 1;
}
