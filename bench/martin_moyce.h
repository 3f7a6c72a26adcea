/* SPDX-License-Identifier: MIT */
/* The dam-break surge front of Martin & Moyce 1952 (Phil. Trans. R. Soc.
 * A 244, column width a = 1.125 in, height 2a; table in docs/validation.md):
 * T = t sqrt(2 g / a), Z = front / a, linearly interpolated. The second
 * reference series beside Koshizuka & Oka (koshizuka_oka.h). */
#ifndef SPH_MARTIN_MOYCE_H
#define SPH_MARTIN_MOYCE_H

static const double mm_T[] = {0.849, 1.212, 1.602, 2.283, 2.950, 3.598, 3.905, 4.592, 4.961, 5.316};
static const double mm_Z[] = {1.245, 1.443, 1.884, 2.689, 3.728, 4.528, 4.999, 5.841, 6.271, 6.717};
enum { MM_POINTS = 10 };

/* Z at T, held at the end values outside the table (it starts at T 0.849). */
static inline double mm_at(double T)
{
    if (T <= mm_T[0]) return mm_Z[0];
    for (int i = 0; i + 1 < MM_POINTS; ++i)
        if (T <= mm_T[i + 1])
            return mm_Z[i] + (mm_Z[i + 1] - mm_Z[i]) * (T - mm_T[i]) / (mm_T[i + 1] - mm_T[i]);
    return mm_Z[MM_POINTS - 1];
}

#endif /* SPH_MARTIN_MOYCE_H */
