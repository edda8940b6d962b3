//! Stage 2½: collision detection, between integration and the solve. Fast
//! particles are swept against static colliders (so they cannot tunnel), then
//! the substep's contacts are made; the solver enforces them with the other
//! constraints, and after it the restitution pass makes impacts bounce.

use glam::DVec3;

use crate::collision::detect::{self, CollisionState};
use crate::constraints::ConstraintStore;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// Whether the world has anything to collide: static colliders, or at least two
/// particles with a radius.
pub(crate) fn needed(state: &CollisionState, constraints: &ConstraintStore) -> bool {
    state.has_members()
        || constraints.static_contact.is_some()
        || constraints.body_contact.is_some()
}

/// Makes this substep's contacts; "up" is against `gravity`.
pub(crate) fn detect(
    particles: &mut Particles,
    state: &mut CollisionState,
    constraints: &mut ConstraintStore,
    order: ConstraintOrder,
    gravity: DVec3,
    h: f64,
) {
    state.up = (-gravity).normalize_or(DVec3::Y);
    state.gravity = gravity.length();
    if let Some(statics) = &mut constraints.static_contact {
        detect::sweep_statics(particles, statics, state);
        detect::static_contacts(particles, state, statics, h);
    }
    if let Some(bodies) = &mut constraints.body_contact {
        detect::body_contacts(particles, state, bodies, h);
        bodies.stabilize(particles);
    }
    if state.has_members() {
        let contacts = constraints.contact.get_or_insert_with(Default::default);
        detect::particle_contacts(particles, state, contacts, order, h);
    }
}

/// After the solve: bounce impacts whose material has restitution.
pub(crate) fn restitution(
    particles: &mut Particles,
    state: &CollisionState,
    constraints: &ConstraintStore,
    h: f64,
) {
    let threshold = state.settings.restitution_threshold;
    if let Some(contacts) = &constraints.contact {
        contacts.restitution(particles, h, threshold);
    }
    if let Some(statics) = &constraints.static_contact {
        statics.restitution(particles, h, threshold);
    }
    if let Some(bodies) = &constraints.body_contact {
        bodies.restitution(particles, h, threshold);
    }
}
