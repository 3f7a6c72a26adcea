/* Density by summation, fluid and boundary (Akinci et al. 2012, eq. 4):
 * rho_i = sum_j m W_ij + sum_b psi_b W_ib, then p_i from the EOS
 * (sph_eos_pressure in src/sph_formulas.h; not with SPH_DFSPH, whose p is
 * the solver's, as sph_pass_density). Also counts fluid neighbours
 * (self excluded) for the stats. Same loop order as sph_pass_density.
 * It lists the neighbours it found (up to SPH_NLIST_K fluid, SPH_BLIST_K
 * boundary per particle) so the pressure kernel need not search again; a
 * particle with more is searched again there, so the lists are a cache, not
 * a cap. */

__kernel void density(__global const float *x, uint n, __constant const float *prm,
                      __global const uint *start, __global const int *cell, uint mask,
                      __global const float *bx, __global const uint *bstart, __global const int *bcell,
                      uint bmask, __global const float *bpsi, __global float *rho_out, __global float *p_out,
                      __global uint *nbr_out, __global uint *bnbr_out, __global uint *nlist,
                      __global uint *blist)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3];
    sph_cl_load(x, i, xi);
    float rho = 0.0f;
    uint nbrs = 0, bnbrs = 0;
    SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, {
        rho += m * sph_kernel_w(&k, r2);
        if (nbrs < SPH_NLIST_K) nlist[SPH_NLIST_K * i + nbrs] = j;
        ++nbrs;
    });
    SPH_CL_FOR_NEIGHBORS(bstart, bcell, bx, bmask, inv_cell, xi, h2, {
        rho += bpsi[j] * sph_kernel_w(&k, r2);
        if (bnbrs < SPH_BLIST_K) blist[SPH_BLIST_K * i + bnbrs] = j;
        ++bnbrs;
    });
    bnbr_out[i] = bnbrs;
    rho_out[i] = rho;
#ifndef SPH_DFSPH
    p_out[i] = sph_eos_pressure(SPH_EOS, rho, prm[P_RHO0], prm[P_STIFF], SPH_PBACK, SPH_CLAMP);
#else
    (void)p_out; /* DFSPH: p is the solver's, kept between substeps (the warm start) */
#endif
    nbr_out[i] = nbrs - 1;
}
