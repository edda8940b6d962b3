//! The Jacobi solver: every multi-particle constraint computes its correction
//! from the same positions into its own slots, then all are applied together.
//! Local constraints (pins, half-spaces) are projected in place afterwards, so
//! the floor still has the last word.
//!
//! A constraint's corrections are mass-weighted, equal and opposite
//! (`Σ m_i d_i = 0`), so applying them together keeps momentum, as long as
//! each constraint's slots are scaled alike. Applied whole they overshoot
//! where a particle has several (two rods pulling one particle the same way
//! each move it all the way), so each constraint's corrections are scaled
//! together by `relaxation / n`, with `n` the largest number of active
//! (non-zero) corrections on any of its particles: a global relaxation factor
//! (Macklin et al. 2014) bounded per constraint. For rods (unit gradients)
//! Gershgorin's theorem puts the eigenvalues of the scaled update in
//! `(0, relaxation]`, so any relaxation below 2 converges. Scaling each
//! particle's own sum by its own count instead (constraint averaging)
//! converges alike but moves the two ends of a constraint by different
//! fractions of their corrections: momentum drifts (a free three-particle
//! chain's centre of mass by metres in seconds) and a passive double pendulum
//! gains energy.
//!
//! Every pass is free of write conflicts (a slot belongs to one constraint, a
//! particle's sum to one task) and sums in a fixed order, so the result is
//! bit-identical for any number of threads; with enough work the passes over
//! particles run on the rayon pool the caller installed.

use glam::DVec3;
use rayon::prelude::*;

use crate::constraints::{ConstraintStore, JacobiSlots};
use crate::particles::Particles;

const PARALLEL_THRESHOLD: usize = 4096;
const PARALLEL_CHUNK: usize = 512;

/// Slot layout and scratch for the Jacobi solver, rebuilt with the solve order.
#[derive(Debug, Default)]
pub struct JacobiLayout {
    /// Per non-local set (in solve order): its range of slots.
    set_ranges: Vec<(usize, usize)>,
    /// Each slot's particle, and where each constraint's slots end.
    slots: JacobiSlots,
    /// Per particle: `slot_index[start[i]..start[i + 1]]` are its slots.
    start: Vec<u32>,
    slot_index: Vec<u32>,
    corrections: Vec<DVec3>,
    /// Per particle: its active (non-zero) corrections this iteration.
    active: Vec<u32>,
    ready: bool,
}

impl JacobiLayout {
    pub fn invalidate(&mut self) {
        self.ready = false;
    }

    fn build(&mut self, constraints: &ConstraintStore, particle_count: usize) {
        let mut slots = JacobiSlots::default();
        self.set_ranges.clear();
        for set in constraints.sets().filter(|s| !s.is_local()) {
            let begin = slots.particles.len();
            set.jacobi_slots(&mut slots);
            self.set_ranges.push((begin, slots.particles.len()));
        }
        // Counting sort of slots by particle (CSR), keeping slot order.
        self.start = vec![0; particle_count + 1];
        for &p in &slots.particles {
            self.start[p as usize + 1] += 1;
        }
        for i in 0..particle_count {
            self.start[i + 1] += self.start[i];
        }
        let mut fill = self.start.clone();
        self.slot_index = vec![0; slots.particles.len()];
        for (slot, &p) in slots.particles.iter().enumerate() {
            self.slot_index[fill[p as usize] as usize] = slot as u32;
            fill[p as usize] += 1;
        }
        self.corrections = vec![DVec3::ZERO; slots.particles.len()];
        self.active = vec![0; particle_count];
        self.slots = slots;
        self.ready = true;
    }

    /// One Jacobi iteration; returns the largest violation met.
    pub fn iterate(
        &mut self,
        constraints: &mut ConstraintStore,
        particles: &mut Particles,
        relaxation: f64,
    ) -> f64 {
        if !self.ready {
            self.build(constraints, particles.len());
        }
        let mut largest = 0.0f64;
        for (set, &(begin, end)) in constraints
            .sets()
            .filter(|s| !s.is_local())
            .zip(&self.set_ranges)
        {
            let slots = &mut self.corrections[begin..end];
            largest = largest.max(set.jacobi_corrections(particles, slots));
        }
        self.scale_per_constraint(relaxation);
        let (start, slot_index, corrections) = (&self.start, &self.slot_index, &self.corrections);
        let gather = |i: usize, p: &mut DVec3| {
            let mut sum = DVec3::ZERO;
            for &slot in &slot_index[start[i] as usize..start[i + 1] as usize] {
                sum += corrections[slot as usize];
            }
            *p += sum;
        };
        let parallel = particles.position.len() >= PARALLEL_THRESHOLD;
        if parallel {
            particles
                .position
                .par_chunks_mut(PARALLEL_CHUNK)
                .enumerate()
                .for_each(|(chunk, positions)| {
                    for (k, p) in positions.iter_mut().enumerate() {
                        gather(chunk * PARALLEL_CHUNK + k, p);
                    }
                });
        } else {
            for (i, p) in particles.position.iter_mut().enumerate() {
                gather(i, p);
            }
        }
        for set in constraints.sets_mut().filter(|s| s.is_local()) {
            largest = largest.max(set.project_all(particles));
        }
        largest
    }

    /// Scales each constraint's corrections, in place, by `relaxation` over
    /// the most active corrections on any of its particles. Two passes over
    /// the slots in order: the counts (integers, the same in any order), then
    /// the scales. An immovable particle's corrections are all zero, so it
    /// counts none and never lowers a scale.
    fn scale_per_constraint(&mut self, relaxation: f64) {
        let JacobiSlots { particles, ends } = &self.slots;
        let (active, corrections) = (&mut self.active, &mut self.corrections);
        active.iter_mut().for_each(|n| *n = 0);
        for (&p, c) in particles.iter().zip(corrections.iter()) {
            if *c != DVec3::ZERO {
                active[p as usize] += 1;
            }
        }
        let mut begin = 0;
        for &end in ends {
            let (range, mut busiest) = (begin..end as usize, 0);
            for &p in &particles[range.clone()] {
                busiest = busiest.max(active[p as usize]);
            }
            if busiest > 1 || relaxation != 1.0 {
                let scale = relaxation / f64::from(busiest.max(1));
                corrections[range].iter_mut().for_each(|c| *c *= scale);
            }
            begin = end as usize;
        }
    }
}
