/* SPDX-License-Identifier: MIT */
/* The dam-break surge front of Koshizuka & Oka 1996 (Nucl. Sci. Eng. 123;
 * table in docs/validation.md): T = t sqrt(2 g / L), Z = front / L, linearly interpolated.
 * One copy for the accuracy study and the tests that check against it. */
#ifndef SPH_KOSHIZUKA_OKA_H
#define SPH_KOSHIZUKA_OKA_H

static const double ko_T[] = {0.0, 0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719, 3.096};
static const double ko_Z[] = {1.0, 1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003, 3.624};

/* Z at T, held at the last value past the table. */
static inline double ko_at(double T)
{
    for (int i = 0; i + 1 < 9; ++i)
        if (T <= ko_T[i + 1])
            return ko_Z[i] + (ko_Z[i + 1] - ko_Z[i]) * (T - ko_T[i]) / (ko_T[i + 1] - ko_T[i]);
    return ko_Z[8];
}

#endif /* SPH_KOSHIZUKA_OKA_H */
