/* SPDX-License-Identifier: MIT */
/* libsph <-> Box2D 2.4 adapter (C linkage; implemented in C++ in
 * src/sph_box2d.cpp, built when Box2D is found: make BOX2D=1, the default
 * when pkg-config finds box2d; CMake -DSPH_BOX2D=ON). Link libsph_box2d and
 * Box2D next to libsph.
 *
 * Units: Box2D works in metres, kilograms and seconds, and so does libsph,
 * so no scale is applied: a 2D world's rest_density (default 1000) is on the
 * same footing as a Box2D fixture's density (kg/m^2), and a fixture of
 * density 500 floats half submerged. Give the sph world the b2World's
 * gravity. Keep bodies at least a few particle spacings across (samples are
 * one spacing apart; Box2D's sweet spot of 0.1-10 m suits spacings of
 * 0.005-0.05 m). */
#ifndef SPH_BOX2D_H
#define SPH_BOX2D_H

#include "sph.h"

#ifdef __cplusplus
class b2World;
class b2Body;
extern "C" {
#else
typedef struct b2World b2World;
typedef struct b2Body b2Body;
#endif

typedef struct sph_b2_adapter sph_b2_adapter;

/// Attaches a 2D sph world to a b2World (both stay the caller's; destroy
/// the adapter first). The adapter's own table (a few KB) comes from malloc.
/// SPH_ERR_INVALID_DIM for a 3D world.
SPH_API sph_status sph_b2_create(sph_world *w, b2World *world, sph_b2_adapter **out);
/// Detaches: removes the bodies it added to the sph world; NULL is ignored.
SPH_API void sph_b2_destroy(sph_b2_adapter *a);
/// Makes the fixtures of body (polygons, circles, edges, chains) fluid
/// boundaries. A static b2Body becomes static boundary samples (level
/// geometry: *out_id is set to 0); a dynamic or kinematic one a two-way
/// coupled sph body with the b2Body's mass, inertia and gravity scale.
/// Add jointed bodies after their joints: a body with joints is moved
/// within a step by its Box2D velocity only (mass 0 in sph_body_def), since
/// the library cannot see the joint; the fluid's force still reaches it.
/// Sensors are skipped. SPH_ERR_INVALID_PARAMETER for a body with no usable
/// fixture; SPH_ERR_CAPACITY_EXCEEDED past the adapter's 256 bodies.
SPH_API sph_status sph_b2_add_body(sph_b2_adapter *a, b2Body *body, sph_body_id *out_id);
/// Forgets a coupled b2Body and removes its sph body (before destroying the
/// b2Body). SPH_ERR_NOT_FOUND if it was not added.
SPH_API sph_status sph_b2_remove_body(sph_b2_adapter *a, b2Body *body);
/// One coupled frame: pushes each body's pose and velocity into the sph
/// world, steps the fluid by dt, applies the fluid's force and torque to the
/// b2Bodies, then steps the b2World (dt, velocity and position iterations).
SPH_API sph_status sph_b2_step(sph_b2_adapter *a, float dt, int velocity_iterations, int position_iterations);
/// The b2Body behind an sph body id, or NULL if the adapter did not add it.
SPH_API b2Body *sph_b2_body_of(const sph_b2_adapter *a, sph_body_id id);

/// Fluid contact callbacks (sph_b2_forward_contacts).
typedef void (*sph_b2_contact_fn)(b2Body *body, const sph_contact_event *contact, void *user);
typedef void (*sph_b2_water_fn)(b2Body *body, int entered, uint32_t contacts, void *user);
/// Hands the last step's fluid contacts (def.contact_event_capacity > 0;
/// sph_world_contact_events) to contact_fn and its entered/left-water
/// events to water_fn, each with its b2Body, as a b2ContactListener would
/// (either callback may be NULL). Returns the contacts handed on; bodies the
/// adapter did not add are skipped.
SPH_API uint32_t sph_b2_forward_contacts(const sph_b2_adapter *a, sph_b2_contact_fn contact_fn,
                                         sph_b2_water_fn water_fn, void *user);

#ifdef __cplusplus
}
#endif

#endif /* SPH_BOX2D_H */
