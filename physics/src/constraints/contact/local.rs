//! The colliding particles copied in broad-phase cell order: the narrow phase
//! and the sweep over the sphere–sphere contacts (which come in cell order)
//! then read and write a compact, mostly forward-moving range of memory instead
//! of jumping across the particle arrays by id, which past the L2 cache costs a
//! memory round trip per contact. The copy is exact, so results are
//! bit-identical to working on the particles.

use glam::DVec3;

use crate::particles::Particles;

#[derive(Clone, Debug, Default)]
pub(crate) struct Local {
    /// `members[k]`: the particle copied into slot `k`.
    pub(crate) members: Vec<u32>,
    pub(crate) position: Vec<DVec3>,
    pub(crate) previous: Vec<DVec3>,
    pub(crate) inv_mass: Vec<f64>,
    pub(crate) radius: Vec<f64>,
}

impl Local {
    /// Copies `members` (slot order) with their positions already gathered.
    pub(crate) fn fill(&mut self, particles: &Particles, members: &[u32], positions: &[DVec3]) {
        self.members.clear();
        self.members.extend_from_slice(members);
        self.position.clear();
        self.position.extend_from_slice(positions);
        let gather = |out: &mut Vec<f64>, from: &[f64]| {
            out.clear();
            out.extend(members.iter().map(|&m| from[m as usize]));
        };
        gather(&mut self.inv_mass, &particles.inv_mass);
        gather(&mut self.radius, &particles.radius);
        self.previous.clear();
        self.previous
            .extend(members.iter().map(|&m| particles.previous[m as usize]));
    }

    /// Copies the inverse masses again (they may have changed since [`Self::fill`]).
    pub(crate) fn reload_masses(&mut self, particles: &Particles) {
        for (w, &m) in self.inv_mass.iter_mut().zip(&self.members) {
            *w = particles.inv_mass[m as usize];
        }
    }

    pub(crate) fn load_positions(&mut self, particles: &Particles) {
        for (p, &m) in self.position.iter_mut().zip(&self.members) {
            *p = particles.position[m as usize];
        }
    }

    pub(crate) fn store_positions(&self, particles: &mut Particles) {
        for (p, &m) in self.position.iter().zip(&self.members) {
            particles.position[m as usize] = *p;
        }
    }
}
