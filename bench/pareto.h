/* SPDX-License-Identifier: MIT */
/* Pareto front of (time, error) points: a point is on the front when no
 * other point is at least as good on both and better on one. Header-only so
 * the accuracy study and its unit test share it. */
#ifndef SPH_PARETO_H
#define SPH_PARETO_H

typedef struct sph_pareto_point {
    double time, error;
    int valid; /* failed runs take no part */
    int on_front;
} sph_pareto_point;

static inline void sph_pareto_mark(sph_pareto_point *p, int n)
{
    for (int i = 0; i < n; ++i) {
        p[i].on_front = p[i].valid;
        for (int j = 0; j < n && p[i].on_front; ++j)
            if (j != i && p[j].valid && p[j].error <= p[i].error && p[j].time <= p[i].time &&
                (p[j].error < p[i].error || p[j].time < p[i].time))
                p[i].on_front = 0;
    }
}

#endif
