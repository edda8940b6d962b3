//! The Jacobi solver: every multi-particle constraint computes its correction
//! from the same positions into its own slots; each particle then moves by
//! `relaxation × (sum of its corrections) / (number of non-zero ones)`
//! (constraint averaging). Local constraints (pins, half-spaces) are projected
//! in place afterwards, so the floor still has the last word.
//!
//! Both passes are free of write conflicts (a slot belongs to one constraint, a
//! particle's sum to one task) and sum in a fixed order, so the result is
//! bit-identical for any number of threads; with enough work they run on the
//! rayon pool the caller installed.

use glam::DVec3;
use rayon::prelude::*;

use crate::constraints::ConstraintStore;
use crate::particles::Particles;

const PARALLEL_THRESHOLD: usize = 4096;
const PARALLEL_CHUNK: usize = 512;

/// Slot layout and scratch for the Jacobi solver, rebuilt with the solve order.
#[derive(Debug, Default)]
pub struct JacobiLayout {
    /// Per non-local set (in solve order): its range of slots.
    set_ranges: Vec<(usize, usize)>,
    /// Per particle: `slot_index[start[i]..start[i + 1]]` are its slots.
    start: Vec<u32>,
    slot_index: Vec<u32>,
    corrections: Vec<DVec3>,
    ready: bool,
}

impl JacobiLayout {
    pub fn invalidate(&mut self) {
        self.ready = false;
    }

    fn build(&mut self, constraints: &ConstraintStore, particle_count: usize) {
        let mut slots = Vec::new();
        self.set_ranges.clear();
        for set in constraints.sets().filter(|s| !s.is_local()) {
            let begin = slots.len();
            set.jacobi_slots(&mut slots);
            self.set_ranges.push((begin, slots.len()));
        }
        // Counting sort of slots by particle (CSR), keeping slot order.
        self.start = vec![0; particle_count + 1];
        for &p in &slots {
            self.start[p as usize + 1] += 1;
        }
        for i in 0..particle_count {
            self.start[i + 1] += self.start[i];
        }
        let mut fill = self.start.clone();
        self.slot_index = vec![0; slots.len()];
        for (slot, &p) in slots.iter().enumerate() {
            self.slot_index[fill[p as usize] as usize] = slot as u32;
            fill[p as usize] += 1;
        }
        self.corrections = vec![DVec3::ZERO; slots.len()];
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
        let (start, slot_index, corrections) = (&self.start, &self.slot_index, &self.corrections);
        let gather = |i: usize, p: &mut DVec3| {
            let mut sum = DVec3::ZERO;
            let mut count = 0u32;
            for &slot in &slot_index[start[i] as usize..start[i + 1] as usize] {
                let d = corrections[slot as usize];
                if d != DVec3::ZERO {
                    sum += d;
                    count += 1;
                }
            }
            if count > 0 {
                *p += sum * (relaxation / f64::from(count));
            }
        };
        if particles.position.len() >= PARALLEL_THRESHOLD {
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
}
