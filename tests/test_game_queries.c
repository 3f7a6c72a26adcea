/* SPDX-License-Identifier: MIT */
/* Issue 22, the second half of tests/test_game.c: velocities and pushes,
 * the raycast and field sampling (src/sph_query.c) and particle-body
 * contacts (src/sph_contacts.c). */
#include "test_game.h"

static void test_velocities_and_pushes(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_tank(backends[b], 0u, &log);
        if (!w) continue;
        float x[2 * 200];
        for (int i = 0; i < 200; ++i) {
            x[2 * i] = 0.005f + TG_DX * (float)(i % 20);
            x[2 * i + 1] = 0.005f + TG_DX * (float)(i / 20);
        }
        sph_particle_id first = 0;
        assert_int_equal(sph_world_add_particles(w, 200, x, NULL, &first), SPH_OK);
        static kin_state a, c;
        read_kin(w, &a);

        const sph_particle_id ids[3] = {first + 3, first + 40, first + 199};
        const float vel[6] = {1.0f, 2.0f, -0.5f, 0.25f, 0.0f, -3.0f};
        const sph_particle_id bad_ids[2] = {first + 3, first + 999};
        assert_int_equal(sph_world_set_particle_velocities(w, 2, bad_ids, vel), SPH_ERR_NOT_FOUND);
        const float nan_vel[6] = {1.0f, 2.0f, NAN, 0.0f};
        assert_int_equal(sph_world_set_particle_velocities(w, 2, ids, nan_vel), SPH_ERR_NONFINITE_INPUT);
        const float fast[6] = {1e9f, 0.0f};
        assert_int_equal(sph_world_set_particle_velocities(w, 1, ids, fast), SPH_ERR_INVALID_PARAMETER);
        read_kin(w, &c);
        assert_memory_equal(a.v, c.v, sizeof a.v); /* nothing changed */
        assert_int_equal(sph_world_set_particle_velocities(w, 3, ids, vel), SPH_OK);
        read_kin(w, &c);
        for (uint32_t r = 0; r < c.n; ++r) {
            const int k = c.id[r] == ids[0] ? 0 : c.id[r] == ids[1] ? 1 : c.id[r] == ids[2] ? 2 : -1;
            const float want[2] = {k >= 0 ? vel[2 * k] : 0.0f, k >= 0 ? vel[2 * k + 1] : 0.0f};
            assert_true(c.v[2 * r] == want[0] && c.v[2 * r + 1] == want[1]);
        }

        /* a fan: +0.5 m/s along x in a box */
        sph_push fan;
        memset(&fan, 0, sizeof fan);
        fan.shape = SPH_REGION_BOX;
        fan.center[0] = 0.1f;
        fan.center[1] = 0.05f;
        fan.half_extents[0] = 0.05f;
        fan.half_extents[1] = 0.03f;
        fan.direction[0] = 2.0f; /* normalised inside */
        fan.strength = 0.5f;
        sph_push bad = fan;
        bad.direction[0] = 0.0f;
        uint32_t count = 7;
        assert_int_equal(sph_world_apply_push(w, &bad, &count), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(count, 0);
        bad = fan;
        bad.center[1] = NAN;
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_NONFINITE_INPUT);
        bad = fan;
        bad.radial = 1; /* radial needs a sphere */
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_INVALID_PARAMETER);
        bad = fan;
        bad.half_extents[1] = -1.0f;
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_INVALID_PARAMETER);
        read_kin(w, &a);
        assert_memory_equal(a.v, c.v, sizeof a.v);
        assert_int_equal(sph_world_apply_push(w, &fan, &count), SPH_OK);
        read_kin(w, &c);
        uint32_t inside = 0;
        for (uint32_t r = 0; r < c.n; ++r) {
            const int in = fabsf(a.x[2 * r] - 0.1f) <= 0.05f && fabsf(a.x[2 * r + 1] - 0.05f) <= 0.03f;
            inside += (uint32_t)in;
            assert_true(c.v[2 * r] == a.v[2 * r] + (in ? 0.5f : 0.0f));
            assert_true(c.v[2 * r + 1] == a.v[2 * r + 1]);
        }
        assert_true(inside > 20);
        assert_int_equal(count, inside);

        /* an explosion: outward, strength 1 at the centre falling to 0 at 0.06 m */
        sph_push boom;
        memset(&boom, 0, sizeof boom);
        boom.shape = SPH_REGION_SPHERE;
        boom.center[0] = 0.1f;
        boom.center[1] = 0.1f;
        boom.radius = 0.06f;
        boom.radial = 1;
        boom.strength = 1.0f;
        a = c;
        assert_int_equal(sph_world_apply_push(w, &boom, &count), SPH_OK);
        read_kin(w, &c);
        inside = 0;
        for (uint32_t r = 0; r < c.n; ++r) {
            const float rx = a.x[2 * r] - 0.1f, ry = a.x[2 * r + 1] - 0.1f, rr = sqrtf(rx * rx + ry * ry);
            const float dvx = c.v[2 * r] - a.v[2 * r], dvy = c.v[2 * r + 1] - a.v[2 * r + 1];
            if (rr <= 0.06f && rr > 0.0f) {
                ++inside;
                assert_true(dvx * rx + dvy * ry > 0.0f); /* outward */
                assert_true(fabsf(sqrtf(dvx * dvx + dvy * dvy) - (1.0f - rr / 0.06f)) < 1e-5f);
            } else {
                assert_true(dvx == 0.0f && dvy == 0.0f);
            }
        }
        assert_int_equal(count, inside);
        /* the step goes on from the pushed state */
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_world_destroy(w);
    }
}

/* ---- raycast and field sampling ------------------------------------------ */

static uint32_t rng_state = 12345u;
static float rnd(void) /* [0, 1) */
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return (float)(rng_state >> 8) / 16777216.0f;
}

/* A settling block of water in the tank (PBF, 40 steps). */
static sph_world *make_settled(sph_backend be, test_log *log)
{
    sph_world *w = make_tank(be, 0u, log);
    if (!w) return NULL;
    const float lo[3] = {0, 0, 0}, hi[3] = {0.4f, 0.12f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    for (int s = 0; s < 40; ++s) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    return w;
}

/* A jittered block of 10k particles, 2 x 0.5 m (no step: the query sees
 * them as added). */
static sph_world *make_block(sph_backend be, test_log *log)
{
    sph_world_def def = game_def(be, 0u, log);
    def.particle_capacity = 12000;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&def, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) return NULL;
    assert_int_equal(st, SPH_OK);
    static float x[2 * 10000];
    for (int i = 0; i < 10000; ++i) {
        x[2 * i] = TG_DX * ((float)(i % 200) + 0.6f * (rnd() - 0.5f));
        x[2 * i + 1] = TG_DX * ((float)(i / 200) + 0.6f * (rnd() - 0.5f));
    }
    assert_int_equal(sph_world_add_particles(w, 10000, x, NULL, NULL), SPH_OK);
    return w;
}

/* The first particle along each of 1000 random rays is the brute-force one
 * (the same sphere test in double; a near tie may go either way, then the
 * fractions agree); a ray down onto the top sees an upward normal. */
static void test_raycast_matches_brute_force(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_block(backends[b], &log);
        if (!w) continue;
        static float kx[2 * 10000];
        static sph_particle_id kid[10000];
        sph_query kq = {0};
        kq.positions = kx;
        kq.ids = kid;
        kq.capacity = 10000;
        uint32_t kn = 0;
        assert_int_equal(sph_world_query(w, &kq, &kn), SPH_OK);
        const float radius = 0.5f * TG_DX;
        uint32_t hits = 0;
        const int rays = backends[b] == SPH_BACKEND_SCALAR ? 1000 : 100;
        for (int r = 0; r < rays; ++r) {
            /* rays of up to 0.2 m, from inside and outside the block */
            const float from[3] = {-0.1f + 2.2f * rnd(), -0.05f + 0.6f * rnd(), 0};
            const float to[3] = {from[0] + 0.2f * (rnd() - 0.5f), from[1] + 0.2f * (rnd() - 0.5f), 0};
            sph_raycast_hit hit;
            assert_int_equal(sph_world_raycast(w, from, to, radius, &hit), SPH_OK);
            double best = INFINITY;
            sph_particle_id best_id = 0;
            for (uint32_t i = 0; i < kn; ++i) {
                const double dx = (double)to[0] - from[0], dy = (double)to[1] - from[1];
                const double fx = (double)from[0] - kx[2 * i], fy = (double)from[1] - kx[2 * i + 1];
                const double a = dx * dx + dy * dy, bb = fx * dx + fy * dy;
                const double c = fx * fx + fy * fy - (double)radius * radius;
                double t;
                if (c <= 0.0) {
                    t = 0.0;
                } else {
                    const double disc = bb * bb - a * c;
                    if (bb >= 0.0 || disc < 0.0) continue;
                    t = (-bb - sqrt(disc)) / a;
                    if (t > 1.0) continue;
                }
                if (t < best) {
                    best = t;
                    best_id = kid[i];
                }
            }
            if (isinf(best)) {
                assert_int_equal(hit.hit, 0);
                continue;
            }
            assert_int_equal(hit.hit, 1);
            ++hits;
            if (hit.id != best_id) assert_true(fabs((double)hit.fraction - best) < 1e-5);
            assert_true(fabs((double)hit.fraction - best) < 1e-4);
            const float nl = sqrtf(hit.normal[0] * hit.normal[0] + hit.normal[1] * hit.normal[1]);
            assert_true(fabsf(nl - 1.0f) < 1e-4f);
        }
        assert_true(hits > (uint32_t)rays / 4);
        /* straight down onto the surface: the normal points up */
        const float from[3] = {0.5f, 0.58f, 0}, to[3] = {0.5f, 0.0f, 0};
        sph_raycast_hit hit;
        assert_int_equal(sph_world_raycast(w, from, to, radius, &hit), SPH_OK);
        assert_int_equal(hit.hit, 1);
        assert_true(hit.point[1] > 0.47f && hit.point[1] < 0.51f);
        assert_true(hit.normal[1] > 0.8f);
        /* bad input */
        const float nan3[3] = {NAN, 0, 0};
        assert_int_equal(sph_world_raycast(w, nan3, to, radius, &hit), SPH_ERR_NONFINITE_INPUT);
        assert_int_equal(hit.hit, 0);
        assert_int_equal(sph_world_raycast(w, from, to, 0.0f, &hit), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_raycast(w, from, to, -1.0f, &hit), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_raycast(w, from, to, radius, NULL), SPH_ERR_NULL_ARGUMENT);
        sph_world_destroy(w);
    }
}

/* Sampled at the particles, the density is the density pass's there (to
 * 1e-5 relative); in the water the point is inside and at rest, above it
 * outside with nothing near. */
static void test_field_sampling(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = make_settled(SPH_BACKEND_SCALAR, &log);
    /* a density pass at the positions the step left (a sort first: the grid) */
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    sph_pass_sort(w, &info);
    sph_pass_density(w, &info);
    static float x[2 * 1024], rho[1024];
    sph_query q = {0};
    q.positions = x;
    q.densities = rho;
    q.capacity = 1024;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    static sph_field_sample f[1024];
    assert_int_equal(sph_world_sample_field(w, n, x, f), SPH_OK);
    double worst = 0.0;
    for (uint32_t i = 0; i < n; ++i) worst = fmax(worst, fabs((double)f[i].density - rho[i]) / rho[i]);
    print_message("  density at %u particles: worst relative difference %.2e\n", (unsigned)n, worst);
    assert_true(worst <= 1e-5);
    const float pts[6] = {0.2f, 0.05f, 0.2f, 0.35f, 0.05f, 0.02f};
    sph_field_sample g[3];
    assert_int_equal(sph_world_sample_field(w, 3, pts, g), SPH_OK);
    assert_int_equal(g[0].inside, 1);
    assert_true(fabsf(g[0].density - 1000.0f) < 60.0f);
    assert_true(g[0].neighbors > 5);
    assert_true(fabsf(g[0].velocity[1]) < 0.1f);
    assert_true(g[0].pressure >= 0.0f);
    assert_int_equal(g[1].inside, 0);
    assert_int_equal(g[1].neighbors, 0);
    assert_true(g[1].density == 0.0f && g[1].velocity[0] == 0.0f);
    assert_int_equal(g[2].inside, 1);
    /* bad input: nothing written */
    const float bad[4] = {0.1f, 0.1f, INFINITY, 0.0f};
    g[0].density = -7.0f;
    assert_int_equal(sph_world_sample_field(w, 2, bad, g), SPH_ERR_NONFINITE_INPUT);
    assert_true(g[0].density == -7.0f);
    assert_int_equal(sph_world_sample_field(w, 2, NULL, g), SPH_ERR_NULL_ARGUMENT);
    sph_world_destroy(w);

    /* queries between steps change nothing the steps compute: a twin that
     * is never queried stays bitwise equal */
    sph_world *a = make_settled(SPH_BACKEND_SIMD, &log), *t = make_settled(SPH_BACKEND_SIMD, &log);
    for (int s = 0; s < 5; ++s) {
        assert_int_equal(sph_world_sample_field(a, 3, pts, g), SPH_OK);
        const float from[3] = {0.2f, 0.3f, 0}, to[3] = {0.25f, 0.0f, 0};
        sph_raycast_hit hit;
        assert_int_equal(sph_world_raycast(a, from, to, 0.005f, &hit), SPH_OK);
        assert_int_equal(hit.hit, 1);
        assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_step(t, 1.0f / 60.0f), SPH_OK);
    }
    static kin_state ka, kt;
    read_kin(a, &ka);
    read_kin(t, &kt);
    assert_int_equal(ka.n, kt.n);
    assert_memory_equal(ka.x, kt.x, sizeof ka.x);
    assert_memory_equal(ka.v, kt.v, sizeof ka.v);
    sph_world_destroy(a);
    sph_world_destroy(t);

    /* OpenCL: the host reads the device's particles */
    w = make_settled(SPH_BACKEND_OPENCL, &log);
    if (w) {
        assert_int_equal(sph_world_sample_field(w, 3, pts, g), SPH_OK);
        assert_int_equal(g[0].inside, 1);
        assert_int_equal(g[1].inside, 0);
        sph_world_destroy(w);
    }
}

/* ---- particle-body contacts ------------------------------------------------ */

/* A box of half the water's density dropped into a settled pool: contacts
 * name the box, their impulses sum to the momentum it received from the
 * fluid (m dv - m g t, within 5 %), it enters the water once; a small
 * buffer counts its overflow. */
static void test_contacts_of_a_dropped_box(void **state)
{
    (void)state;
    const sph_backend bes[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD};
    for (int b = 0; b < 2; ++b) {
        for (int small = 0; small <= (b == 0); ++small) { /* the overflow case on scalar only */
            test_log log;
            sph_world_def def = game_def(bes[b], 0u, &log);
            def.particle_spacing = 0.02f;
            def.contact_event_capacity = small ? 8 : 4096;
            def.domain_max[1] = 2.0f;
            sph_world *w = NULL;
            assert_int_equal(sph_world_create(&def, &w), SPH_OK);
            const float tmin[3] = {0, 0, 0}, tmax[3] = {1.0f, 0.8f, 0};
            assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.06f, SPH_BOX_OPEN_TOP, NULL),
                             SPH_OK);
            const float lo[3] = {0, 0, 0}, hi[3] = {1.0f, 0.3f, 0};
            assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
            for (int s = 0; s < 30; ++s) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_body_def bd = sph_body_def_default();
            bd.shape = SPH_SHAPE_BOX;
            bd.half_extents[0] = 0.1f;
            bd.half_extents[1] = 0.05f;
            bd.position[0] = 0.5f;
            bd.position[1] = 0.45f;
            bd.linear_velocity[1] = -1.0f;
            bd.mass = 0.5f * 1000.0f * 0.2f * 0.1f;
            sph_body_id box = 0;
            assert_int_equal(sph_world_add_body(w, &bd, &box), SPH_OK);
            const sph_body *body = &w->bodies[(box - 1u) & 0xFFFFu];
            const float v0 = body->lin[1];
            double sum[2] = {0, 0}, fluid[2] = {0, 0}, t = 0.0;
            int entered = 0, left = 0;
            uint64_t dropped_total = 0;
            for (int s = 0; s < 45; ++s) {
                assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
                sph_stats st;
                assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
                t += 1.0 / 60.0 - st.dt_dropped;
                const sph_contact_event *ev = NULL;
                uint32_t n = 0;
                uint64_t dropped = 0;
                assert_int_equal(sph_world_contact_events(w, &ev, &n, &dropped), SPH_OK);
                assert_true(n <= def.contact_event_capacity);
                assert_int_equal(n + dropped, st.contacts);
                dropped_total += dropped;
                for (uint32_t k = 0; k < n; ++k) {
                    assert_int_equal(ev[k].body, box);
                    if (k) assert_true(ev[k].particle > ev[k - 1].particle);
                    const float nl =
                        sqrtf(ev[k].normal[0] * ev[k].normal[0] + ev[k].normal[1] * ev[k].normal[1]);
                    assert_true(fabsf(nl - 1.0f) < 1e-4f);
                    sum[0] += ev[k].impulse[0];
                    sum[1] += ev[k].impulse[1];
                }
                float f[3], tq[3];
                assert_int_equal(sph_body_get_force(w, box, f, tq), SPH_OK);
                fluid[0] += (double)f[0] * (1.0 / 60.0 - st.dt_dropped);
                fluid[1] += (double)f[1] * (1.0 / 60.0 - st.dt_dropped);
                const sph_body_water_event *we = NULL;
                uint32_t nw = 0;
                assert_int_equal(sph_world_body_water_events(w, &we, &nw), SPH_OK);
                for (uint32_t k = 0; k < nw; ++k) {
                    assert_int_equal(we[k].body, box);
                    entered += we[k].entered;
                    left += !we[k].entered;
                }
            }
            /* the momentum it received from the fluid: m dv less gravity's */
            const double got =
                (double)bd.mass * ((double)body->lin[1] - v0) - (double)bd.mass * def.gravity[1] * t;
            print_message(
                "  %s, %u-event buffer: contacts' impulse (%.4f, %.4f), fluid's (%.4f, %.4f), m dv - m g t "
                "%.4f N s, %lu dropped, entered %d left %d\n",
                b ? "simd" : "scalar", (unsigned)def.contact_event_capacity, sum[0], sum[1], fluid[0],
                fluid[1], got, (unsigned long)dropped_total, entered, left);
            assert_int_equal(entered, 1);
            assert_int_equal(left, 0);
            if (small) {
                assert_true(dropped_total > 0);
                sph_stats st;
                assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
                assert_int_equal(st.contacts_dropped, dropped_total);
            } else {
                assert_int_equal(dropped_total, 0);
                assert_true(got > 0.5); /* the water held it up */
                assert_true(fabs(sum[1] - got) <= 0.05 * fabs(got));
                assert_true(fabs(sum[0]) <= 0.05 * fabs(got));
            }
            assert_int_equal(sph_world_remove_body(w, box), SPH_OK);
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            uint32_t n = 9;
            assert_int_equal(sph_world_contact_events(w, NULL, &n, NULL), SPH_OK);
            assert_int_equal(n, 0);
            sph_world_destroy(w);
        }
    }
}

/* sph_world_set_viscosity: bad values change nothing; a thick fluid stops
 * two sliding layers sooner than its twin, on every backend. */
static void test_set_viscosity(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *thick = make_tank(backends[b], 0u, &log), *thin = make_tank(backends[b], 0u, &log);
        if (!thick) continue;
        assert_int_equal(sph_world_set_viscosity(thick, NAN), SPH_ERR_NONFINITE_INPUT);
        assert_int_equal(sph_world_set_viscosity(thick, -1.0f), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_set_viscosity(thick, 2e6f), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_set_viscosity(NULL, 1.0f), SPH_ERR_MISUSE);
        /* no gravity (sph_world_set_gravity), two layers sliding past each other */
        const float zero[3] = {0.0f, 0.0f, 0.0f};
        const float lo1[3] = {0.1f, 0.1f, 0}, hi1[3] = {0.3f, 0.15f, 0}, v1[3] = {0.5f, 0.0f, 0.0f};
        const float lo2[3] = {0.1f, 0.15f, 0}, hi2[3] = {0.3f, 0.2f, 0}, v2[3] = {-0.5f, 0.0f, 0.0f};
        double ke[2];
        for (int k = 0; k < 2; ++k) {
            sph_world *w = k ? thin : thick;
            assert_int_equal(sph_world_set_gravity(w, zero), SPH_OK);
            assert_int_equal(sph_world_add_box(w, lo1, hi1, v1, NULL), SPH_OK);
            assert_int_equal(sph_world_add_box(w, lo2, hi2, v2, NULL), SPH_OK);
            /* thick 50 Pa s against thin 0.01: at PBF's frame-size substeps
             * the explicit viscosity is capped at one smoothing a substep
             * (sph_pbf_substep_dt), which the default 1 Pa s already
             * reaches at this spacing */
            assert_int_equal(sph_world_set_viscosity(w, k == 0 ? 50.0f : 0.01f), SPH_OK);
            for (int s = 0; s < 6; ++s) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_stats st;
            assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
            ke[k] = st.kinetic_energy;
        }
        print_message("  %s: kinetic energy %.4g J thick, %.4g J thin\n", backend_names[b], ke[0], ke[1]);
        assert_true(ke[0] < 0.9 * ke[1]);
        sph_world_destroy(thick);
        sph_world_destroy(thin);
    }
}

/* OpenCL (WCSPH: its PBF refuses bodies): a box resting on water gets
 * contacts whose impulses sum to the fluid's impulse on it. */
static void test_contacts_on_opencl(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = game_def(SPH_BACKEND_OPENCL, 0u, &log);
    def.solver = SPH_SOLVER_WCSPH;
    def.particle_spacing = 0.02f;
    def.contact_event_capacity = 1024;
    sph_world *w = NULL;
    const sph_status cst = sph_world_create(&def, &w);
    if (cst == SPH_ERR_BACKEND_UNAVAILABLE) {
        skip();
        return;
    }
    assert_int_equal(cst, SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.6f, 0.4f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.06f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.6f, 0.14f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    sph_body_def bd = sph_body_def_default();
    bd.half_extents[0] = 0.1f;
    bd.half_extents[1] = 0.04f;
    bd.position[0] = 0.3f;
    bd.position[1] = 0.19f;
    sph_body_id box = 0;
    assert_int_equal(sph_world_add_body(w, &bd, &box), SPH_OK); /* kinematic: held in place */
    uint32_t total = 0;
    for (int s = 0; s < 4; ++s) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        const sph_contact_event *ev = NULL;
        uint32_t n = 0;
        assert_int_equal(sph_world_contact_events(w, &ev, &n, NULL), SPH_OK);
        double sum = 0.0;
        for (uint32_t k = 0; k < n; ++k) {
            assert_int_equal(ev[k].body, box);
            sum += ev[k].impulse[1];
        }
        float f[3], t[3];
        assert_int_equal(sph_body_get_force(w, box, f, t), SPH_OK);
        const double fluid = (double)f[1] / 60.0;
        if (n) assert_true(fabs(sum - fluid) <= 1e-3 * fabs(fluid) + 1e-6);
        total += n;
    }
    print_message("  opencl: %u contacts over 4 frames\n", (unsigned)total);
    assert_true(total > 20);
    sph_world_destroy(w);
}

/* sph_world_set_surface_tension: bad values change nothing; set between
 * steps, a world steps bitwise as its twin created with those values. */
static void test_set_surface_tension(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w[2] = {NULL, NULL};
        for (int k = 0; k < 2; ++k) {
            sph_world_def def = game_def(backends[b], 0u, &log);
            def.effects = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION;
            def.surface_tension = k ? 5.0f : 1.0f;
            def.adhesion = k ? 20.0f : 1.0f;
            const sph_status st = sph_world_create(&def, &w[k]);
            if (st == SPH_ERR_BACKEND_UNAVAILABLE) break;
            assert_int_equal(st, SPH_OK);
            const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0};
            assert_int_equal(sph_world_add_boundary_box(w[k], tmin, tmax, 0.03f, SPH_BOX_OPEN_TOP, NULL),
                             SPH_OK);
            const float lo[3] = {0.0f, 0.0f, 0}, hi[3] = {0.12f, 0.12f, 0};
            assert_int_equal(sph_world_add_box(w[k], lo, hi, NULL, NULL), SPH_OK);
        }
        if (!w[1]) {
            sph_world_destroy(w[0]);
            continue;
        }
        assert_int_equal(sph_world_set_surface_tension(w[0], NAN, 1.0f), SPH_ERR_NONFINITE_INPUT);
        assert_int_equal(sph_world_set_surface_tension(w[0], 1.0f, -1.0f), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_set_surface_tension(w[0], 2e6f, 1.0f), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_set_surface_tension(w[0], 5.0f, 20.0f), SPH_OK);
        for (int s = 0; s < 5; ++s)
            for (int k = 0; k < 2; ++k) assert_int_equal(sph_world_step(w[k], 1.0f / 60.0f), SPH_OK);
        static kin_state a, c;
        read_kin(w[0], &a);
        read_kin(w[1], &c);
        assert_int_equal(a.n, c.n);
        assert_memory_equal(a.x, c.x, sizeof a.x);
        assert_memory_equal(a.v, c.v, sizeof a.v);
        sph_world_destroy(w[0]);
        sph_world_destroy(w[1]);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_velocities_and_pushes),       cmocka_unit_test(test_set_viscosity),
        cmocka_unit_test(test_raycast_matches_brute_force), cmocka_unit_test(test_field_sampling),
        cmocka_unit_test(test_contacts_of_a_dropped_box),   cmocka_unit_test(test_contacts_on_opencl),
        cmocka_unit_test(test_set_surface_tension),
    };
    /* SPH_TEST_FILTER=test_emitter* runs only the tests whose names match */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
