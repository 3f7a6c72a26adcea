/* SPDX-License-Identifier: MIT */
/* Dam break (2D or 3D): a water column of width L and height 2L collapses in a
 * tank 4L wide, as in Koshizuka & Oka 1996 and Martin & Moyce 1952. Prints a
 * progress line per reported frame and a summary with the surge front Z/L
 * against T = t sqrt(2 g / L) next to the Koshizuka & Oka measurements.
 *
 *   dam_break [--n N] [--dim 2|3] [--time SECONDS] [--quiet]
 */
#include "sph.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_s(void) { return (double)clock() / CLOCKS_PER_SEC; }

static void usage(FILE *f)
{
    fprintf(f, "usage: dam_break [--n N] [--dim 2|3] [--time SECONDS] [--quiet]\n"
               "  --n N       particles, >= 100 (default 16000)\n"
               "  --dim D     2 or 3 (default 2)\n"
               "  --time S    simulated seconds, > 0 (default 1)\n"
               "  --quiet     no per-frame lines (default: a line per frame)\n"
               "  --help, -h  this text\n");
}

int main(int argc, char **argv)
{
    int n_target = 16000, dim = 2, quiet = 0;
    double t_end = 1.0;
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--n") && i + 1 < argc)
            n_target = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--dim") && i + 1 < argc)
            dim = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--time") && i + 1 < argc)
            t_end = atof(argv[++i]);
        else if (!strcmp(argv[i], "--quiet"))
            quiet = 1;
        else {
            fprintf(stderr, "dam_break: unknown flag or missing value: %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (n_target < 100 || (dim != 2 && dim != 3) || !(t_end > 0.0)) {
        fprintf(stderr, "dam_break: need --n >= 100, --dim 2 or 3, --time > 0\n");
        return 2;
    }
    const float L = 0.5f, g = 9.81f;
    /* column L x 2L (x depth L/2 in 3D) holds n_target particles */
    const double vol = dim == 2 ? 2.0 * L * L : 2.0 * L * L * 0.5 * L;
    const float dx = (float)pow(vol / n_target, 1.0 / dim);

    sph_world_def def = sph_world_def_default();
    def.dim = dim;
    def.particle_spacing = dx;
    def.particle_capacity = (uint32_t)(n_target * 1.2) + 64;
    def.boundary_capacity = dim == 2 ? 20000 : 400000;
    sph_world *w = NULL;
    sph_status st = sph_world_create(&def, &w);
    if (st != SPH_OK) {
        fprintf(stderr, "create: %s\n", sph_status_string(st));
        return 1;
    }
    float tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, 0.5f * L};
    st = sph_world_add_boundary_box(w, tmin, tmax, 2.0f * dx, SPH_BOX_CLOSED, NULL);
    if (st != SPH_OK) {
        fprintf(stderr, "boundary: %s\n", sph_status_string(st));
        return 1;
    }
    float cmin[3] = {0, 0, 0}, cmax[3] = {L, 2 * L, 0.5f * L};
    uint32_t count = 0;
    st = sph_world_add_box(w, cmin, cmax, NULL, &count);
    if (st != SPH_OK) {
        fprintf(stderr, "fluid: %s\n", sph_status_string(st));
        return 1;
    }
    float *pos = (float *)malloc(sizeof(float) * (size_t)dim * count);
    printf("dam break %dD: %u particles, spacing %.4f m, h %.4f m, L %.2f m, %.2f s\n", dim, (unsigned)count,
           (double)dx, (double)sph_world_smoothing_radius(w), (double)L, t_end);

    const float frame = 1.0f / 60.0f;
    const int frames = (int)ceil(t_end / frame);
    double cpu = 0.0;
    uint64_t substeps = 0;
    double front_T[64];
    double front_Z[64];
    int nfront = 0;
    double next_T = 0.0;
    for (int f = 0; f < frames; ++f) {
        double t0 = now_s();
        st = sph_world_step(w, frame);
        cpu += now_s() - t0;
        if (st != SPH_OK) {
            fprintf(stderr, "step %d: %s\n", f, sph_status_string(st));
            return 1;
        }
        sph_stats s;
        sph_world_get_stats(w, &s);
        substeps += s.substeps;
        sph_query q = {0};
        q.positions = pos;
        q.capacity = count;
        uint32_t got = 0;
        sph_world_query(w, &q, &got);
        float xmax = 0.0f;
        for (uint32_t i = 0; i < got; ++i) xmax = pos[(size_t)dim * i] > xmax ? pos[(size_t)dim * i] : xmax;
        double T = s.simulated_time * sqrt(2.0 * g / L);
        if (T >= next_T && nfront < 64) {
            front_T[nfront] = T;
            front_Z[nfront++] = xmax / L;
            next_T += 0.25;
        }
        if (!quiet && (f % 2 == 1 || f == frames - 1))
            printf("frame %3d/%d  t %.3f s  substeps %3u  rho err %.2f%%  vmax %.2f m/s  front Z/L %.3f  "
                   "%.1f ms/frame\n",
                   f + 1, frames, s.simulated_time, (unsigned)s.substeps, 100.0 * s.max_density_error,
                   (double)s.max_speed, xmax / L, 1000.0 * cpu / (f + 1));
    }
    sph_stats s;
    sph_world_get_stats(w, &s);
    printf("\nsummary: %u particles, %d frames, %llu substeps (%.1f per frame), mean neighbours %.1f\n",
           (unsigned)s.particle_count, frames, (unsigned long long)substeps, (double)substeps / frames,
           (double)s.mean_neighbors);
    printf("         %.2f ms per substep, %.1f ns per particle per substep, %.1f ms per frame\n",
           1000.0 * cpu / (double)substeps, 1e9 * cpu / ((double)substeps * s.particle_count),
           1000.0 * cpu / frames);
    printf("         removed out of domain: %llu\n", (unsigned long long)s.removed_out_of_domain);
    printf("surge front (Koshizuka & Oka 1996: T 0.769 Z 1.252, T 1.537 Z 1.892, T 2.323 Z 2.615, T 3.096 Z "
           "3.624)\n");
    for (int i = 0; i < nfront; ++i) printf("  T %.2f  Z/L %.3f\n", front_T[i], front_Z[i]);
    free(pos);
    sph_world_destroy(w);
    return 0;
}
