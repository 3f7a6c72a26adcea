/* SPDX-License-Identifier: MIT */
/* Status strings and the version, generated from the one list in sph.h. */
#include "sph_internal.h"

int sph_version(void) { return SPH_VERSION; }

const char *sph_status_string(sph_status status)
{
    switch (status) {
#define SPH_STATUS_TEXT_(name, text)                                                                         \
    case name: return text;
        SPH_STATUS_LIST(SPH_STATUS_TEXT_)
#undef SPH_STATUS_TEXT_
    default: return "unknown status";
    }
}

const char *sph_status_name(sph_status status)
{
    switch (status) {
#define SPH_STATUS_NAME_(name, text)                                                                         \
    case name: return #name;
        SPH_STATUS_LIST(SPH_STATUS_NAME_)
#undef SPH_STATUS_NAME_
    default: return "SPH_STATUS_UNKNOWN";
    }
}

const char *sph_pass_name(sph_pass pass)
{
    static const char *const names[SPH_PASS_COUNT] = {
        "sort",         "density",          "pressure",      "viscosity",    "integrate",
        "normals",      "surface_tension",  "adhesion",      "body_samples", "body_forces",
        "dfsph_factor", "divergence_solve", "density_solve", "xsph",         "pbf_predict",
        "pbf_solve",    "pbf_apply"};
    return (pass >= 0 && pass < SPH_PASS_COUNT) ? names[pass] : "unknown";
}
