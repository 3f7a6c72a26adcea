/* SPDX-License-Identifier: MIT */
/* Viscosity by the kernel Laplacian (Mueller 2003, eq. 14), as
 * sph_pass_viscosity: a_i += (mu / rho_i) sum_j m (v_j - v_i) / rho_j L(r_ij).
 * Only in the program when the world enables SPH_EFFECT_VISCOSITY. It runs
 * inside the pressure kernel's neighbour loop (cl/sph_pressure.cl): one
 * neighbour search for both forces, the search being most of the cost. */
#ifdef SPH_VISCOSITY

/* One neighbour j's term; sees i's vi[3], j, r, m, k and the accumulator. */
#define SPH_VISCOSITY_PAIR(vacc, MR_J)                                                                       \
    do {                                                                                                     \
        const float sv_ = (MR_J)*sph_kernel_visc_lap(&k, r);                                                 \
        SPH_CL_UNROLL for (int d_ = 0; d_ < SPH_DIM; ++d_)(vacc)[d_] +=                                      \
            sv_ * (v[SPH_DIM * j + d_] - vi[d_]);                                                            \
    } while (0)

#endif
