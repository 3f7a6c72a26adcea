/* Gravity plus the symmetric pressure acceleration (Monaghan 1992; Mueller
 * 2003, eq. 10) and the boundary term of Akinci et al. 2012, eq. 10, exactly
 * as sph_pass_pressure (see its comment for why the single wall term):
 *   a_i = g - sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij
 *           - sum_b psi_b (p_i/rho_i^2) grad W_ib */

__kernel void pressure(__global const float *x, uint n, __constant const float *prm,
                       __global const uint *start, __global const int *cell, uint mask,
                       __global const float *bx, __global const uint *bstart, __global const int *bcell,
                       uint bmask, __global const float *bpsi, __global const float *rho,
                       __global const float *p, __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3];
    sph_cl_load(x, i, xi);
    const float pi_term = p[i] / (rho[i] * rho[i]);
    float acc[3] = {prm[P_GRAVITY], prm[P_GRAVITY + 1], prm[P_GRAVITY + 2]};
    SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, {
        const float pj_term = p[j] / (rho[j] * rho[j]);
        const float s = -m * (pi_term + pj_term) * sph_kernel_grad_factor(&k, sqrt(r2));
        for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];
    });
    SPH_CL_FOR_NEIGHBORS(bstart, bcell, bx, bmask, inv_cell, xi, h2, {
        const float s = -bpsi[j] * pi_term * sph_kernel_grad_factor(&k, sqrt(r2));
        for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];
    });
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = acc[d];
}
