/* Viscosity by the kernel Laplacian (Mueller 2003, eq. 14), as
 * sph_pass_viscosity: a_i += (mu / rho_i) sum_j m (v_j - v_i) / rho_j L(r_ij).
 * Only in the program when the world enables SPH_EFFECT_VISCOSITY. */
#ifdef SPH_VISCOSITY

__kernel void viscosity(__global const float *x, uint n, __constant const float *prm,
                        __global const uint *start, __global const int *cell, uint mask,
                        __global const float *v, __global const float *rho, __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3], vi[3];
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    float acc[3] = {0.0f, 0.0f, 0.0f};
    SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, {
        const float s = m / rho[j] * sph_kernel_visc_lap(&k, sqrt(r2));
        for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * (v[SPH_DIM * j + d] - vi[d]);
    });
    const float c = prm[P_MU] / rho[i];
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] += c * acc[d];
}

#endif
