//! Fixed position: "this particle must stay at `target`".
//!
//! Derivation: minimise `m |d|²` subject to `p + d = target`; the constraint
//! leaves one choice, `d = target - p`, whatever the mass. The target may move
//! (a kinematic handle: [`crate::World::set_pin_target`]); the pinned particle
//! then follows it, and Verlet turns that motion into velocity. An immovable
//! particle (infinite mass) is never moved, even by its pin.

use glam::DVec3;

use super::{ConstraintKind, ConstraintSet};
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// A stable handle to a pin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PinId(pub u32);

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pin {
    pub particle: u32,
    pub target: DVec3,
}

/// Pins in insertion order (each moves one particle, so no colouring is needed).
#[derive(Debug, Default)]
pub struct PinSet {
    pub(crate) pins: Vec<Pin>,
}

impl PinSet {
    pub fn pins(&self) -> &[Pin] {
        &self.pins
    }
}

#[inline(always)]
fn project_pin(pin: &Pin, particles: &mut Particles) -> f64 {
    let i = pin.particle as usize;
    let offset = pin.target - particles.position[i];
    if particles.inv_mass[i] > 0.0 {
        particles.position[i] = pin.target;
    }
    offset.length()
}

impl ConstraintSet for PinSet {
    fn name(&self) -> &'static str {
        ConstraintKind::Pin.name()
    }
    fn len(&self) -> usize {
        self.pins.len()
    }
    fn prepare(&mut self, _particles: &Particles, _order: ConstraintOrder) {}
    fn couple(&self, _join: &mut dyn FnMut(u32, u32)) {}
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        self.pins
            .iter()
            .map(|pin| project_pin(pin, particles))
            .fold(0.0, f64::max)
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        project_pin(&self.pins[index], particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let pin = &self.pins[index];
        (pin.target - particles.position[pin.particle as usize]).length()
    }
    fn is_local(&self) -> bool {
        true
    }
}
