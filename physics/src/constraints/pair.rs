//! Constraints between two particles: distance (rod), at least, at most.
//!
//! Derivation (the seed's, for unequal masses). Minimise
//! `m_a |d_a|² + m_b |d_b|²` subject to `|(p_a + d_a) - (p_b + d_b)| = L`.
//! The Lagrange conditions give `m_a d_a = -λ n` and `m_b d_b = λ n` with
//! `n = (p_a - p_b) / |p_a - p_b|`: both displacements lie along `n`, so the
//! distance changes by `-(w_a + w_b) λ` where `w = 1/m`. Setting that to
//! `-(|p_a - p_b| - L)` gives `λ = C / (w_a + w_b)` with `C = |p_a - p_b| - L`:
//!
//! `d_a = -w_a / (w_a + w_b) · C · n`, `d_b = +w_b / (w_a + w_b) · C · n`.
//!
//! This is the seed's `pa += mb/(ma+mb) δ v` written with inverse masses, which
//! also covers infinite mass (`w = 0`: that particle does not move). The
//! inequality kinds project only when violated (`C < 0` for at least, `C > 0`
//! for at most) and otherwise move nothing. Coincident particles have no `n`:
//! the engine then separates them along +x, deterministically.

use std::marker::PhantomData;

use glam::DVec3;
use rayon::prelude::*;

use super::coloring::{self, Batches};
use super::{ConstraintKind, ConstraintSet, JacobiSlots, Largest, Tally, Untallied, Violation};
use crate::math::DIRECTION_EPSILON;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// Above this many constraints the Jacobi pass runs on the rayon pool.
const PARALLEL_THRESHOLD: usize = 4096;
const PARALLEL_CHUNK: usize = 1024;

/// Which way a pair constraint acts.
pub trait PairRule: std::fmt::Debug + Send + Sync + 'static {
    const KIND: ConstraintKind;
    /// Whether a constraint whose `|a-b| - L` is `error` must be projected.
    fn active(error: f64) -> bool;
    /// The violation in metres: `|error|` when active, at most 0 when not, so
    /// the largest violation of a sweep can be taken over every constraint
    /// without asking which were active.
    fn violation(error: f64) -> f64;
}

/// `|a - b| = L`: a rigid rod.
#[derive(Debug, Clone, Copy, Default)]
pub struct Rod;
/// `|a - b| >= L`: two spheres that may not overlap.
#[derive(Debug, Clone, Copy, Default)]
pub struct AtLeast;
/// `|a - b| <= L`: an inextensible rope that can fold.
#[derive(Debug, Clone, Copy, Default)]
pub struct AtMost;

impl PairRule for Rod {
    const KIND: ConstraintKind = ConstraintKind::Distance;
    #[inline(always)]
    fn active(_error: f64) -> bool {
        true
    }
    #[inline(always)]
    fn violation(error: f64) -> f64 {
        error.abs()
    }
}
impl PairRule for AtLeast {
    const KIND: ConstraintKind = ConstraintKind::MinDistance;
    #[inline(always)]
    fn active(error: f64) -> bool {
        error < 0.0
    }
    #[inline(always)]
    fn violation(error: f64) -> f64 {
        -error
    }
}
impl PairRule for AtMost {
    const KIND: ConstraintKind = ConstraintKind::MaxDistance;
    #[inline(always)]
    fn active(error: f64) -> bool {
        error > 0.0
    }
    #[inline(always)]
    fn violation(error: f64) -> f64 {
        error
    }
}

/// One pair constraint: particle indices and the length `L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairConstraint {
    pub a: u32,
    pub b: u32,
    pub length: f64,
}

/// All pair constraints of one rule, in insertion order and in solve order.
#[derive(Debug, Default)]
pub struct PairSet<R> {
    added: Vec<PairConstraint>,
    solve: Vec<PairConstraint>,
    batches: Batches,
    /// Whether some independent batch is large enough for lanes (set by
    /// `prepare`); when none is, a sweep is one loop over the solve order.
    lanes: bool,
    rule: PhantomData<R>,
}

impl<R: PairRule> PairSet<R> {
    pub fn new() -> Self {
        Self {
            added: Vec::new(),
            solve: Vec::new(),
            batches: Batches::default(),
            lanes: false,
            rule: PhantomData,
        }
    }

    /// Adds a constraint; returns its insertion index. The solve order is rebuilt
    /// by the next `prepare`.
    pub fn push(&mut self, constraint: PairConstraint) -> u32 {
        self.added.push(constraint);
        (self.added.len() - 1) as u32
    }

    /// The constraints in insertion order.
    pub fn constraints(&self) -> &[PairConstraint] {
        &self.added
    }

    /// The constraints in solve order (valid after the world prepared them).
    pub fn solve_order(&self) -> &[PairConstraint] {
        &self.solve
    }

    /// Whether a sweep takes the solve order one by one ([`project_in_order`]):
    /// no batch is large enough for lanes.
    pub(crate) fn sweeps_one_by_one(&self) -> bool {
        !self.lanes
    }

    /// Number of independent batches in the current solve order.
    pub fn batch_count(&self) -> usize {
        self.batches.count()
    }
}

/// The displacement of `a` (`b` gets the opposite, scaled by its own weight):
/// returns `(error, correction)` where `a -= correction * w_a`, `b += correction * w_b`.
#[inline(always)]
fn pair_correction<R: PairRule>(
    c: &PairConstraint,
    pa: DVec3,
    pb: DVec3,
    w_sum: f64,
) -> Option<(f64, DVec3)> {
    let delta = pa - pb;
    let length = delta.length();
    let error = length - c.length;
    if !R::active(error) || w_sum == 0.0 {
        return None;
    }
    let correction = if length > DIRECTION_EPSILON {
        delta * (error / (length * w_sum))
    } else {
        DVec3::X * (error / w_sum)
    };
    Some((error, correction))
}

/// Projects `c` in place and adds its violation before to `tally` (at most 0
/// when it is satisfied: then nothing moved). Both ends immovable: nothing
/// moves, 0. Both positions are read before the immovable test, as a loop
/// written by hand would (PERF: the inequality kinds' loops then need no
/// extra instruction per constraint).
#[inline(always)]
fn project_pair<R: PairRule, T: Tally>(
    c: &PairConstraint,
    pos: &mut [DVec3],
    inv_mass: &[f64],
    tally: &mut T,
) {
    let (a, b) = (c.a as usize, c.b as usize);
    let (wa, wb) = (inv_mass[a], inv_mass[b]);
    let w = wa + wb;
    let delta = pos[a] - pos[b];
    let length = delta.length();
    let error = length - c.length;
    if w == 0.0 {
        tally.add(w); // the violation, 0 (`w` saves loading a constant)
        return;
    }
    if !R::active(error) {
        tally.add(R::violation(error));
        return;
    }
    let correction = if length > DIRECTION_EPSILON {
        delta * (error / (length * w))
    } else {
        coincident_correction(error, w)
    };
    pos[a] -= correction * wa;
    pos[b] += correction * wb;
    tally.add(R::violation(error));
}

/// [`project_pair`] returning the violation.
#[inline(always)]
fn project_pair_violation<R: PairRule>(
    c: &PairConstraint,
    pos: &mut [DVec3],
    inv_mass: &[f64],
) -> f64 {
    let mut violation = Violation(0.0);
    project_pair::<R, _>(c, pos, inv_mass, &mut violation);
    violation.0
}

/// The correction of coincident particles, which have no direction: along +x.
/// Rare, so out of line: the common path stays free of it.
#[cold]
#[inline(never)]
fn coincident_correction(error: f64, w_sum: f64) -> DVec3 {
    DVec3::X * (error / w_sum)
}

/// One by one, in order, each violation added to `tally`. The loop a small
/// set runs: the same work per constraint as a hand-written projection loop,
/// plus what the tally keeps. (Tallies go by value, so they stay in registers.)
#[inline(always)]
pub(crate) fn project_in_order<R: PairRule, T: Tally>(
    constraints: &[PairConstraint],
    pos: &mut [DVec3],
    inv_mass: &[f64],
    mut tally: T,
) -> T {
    for c in constraints {
        project_pair::<R, T>(c, pos, inv_mass, &mut tally);
    }
    tally
}

/// Constraints processed side by side: a batch has no two constraints on one
/// movable particle, so `LANES` of them can be gathered, solved in lock-step
/// (the compiler turns the lane loops into SIMD: four square roots and
/// divisions at once) and scattered back, with the same result as one by one.
const LANES: usize = 4;

/// Batches smaller than this are solved one by one: gathering them into lanes
/// costs more than it saves.
const LANES_FROM: usize = 64;

fn project_independent<R: PairRule>(
    constraints: &[PairConstraint],
    pos: &mut [DVec3],
    inv_mass: &[f64],
) -> f64 {
    let mut largest = [0.0f64; LANES];
    let (chunks, rest) = constraints.as_chunks::<LANES>();
    for chunk in chunks {
        let mut delta = [[0.0f64; LANES]; 3];
        let (mut wa, mut wb, mut length) = ([0.0f64; LANES], [0.0f64; LANES], [0.0f64; LANES]);
        for k in 0..LANES {
            let c = &chunk[k];
            let (a, b) = (c.a as usize, c.b as usize);
            let d = pos[a] - pos[b];
            delta[0][k] = d.x;
            delta[1][k] = d.y;
            delta[2][k] = d.z;
            wa[k] = inv_mass[a];
            wb[k] = inv_mass[b];
            length[k] = c.length;
        }
        let mut scale = [0.0f64; LANES];
        let mut degenerate = false;
        for k in 0..LANES {
            let current =
                (delta[0][k] * delta[0][k] + delta[1][k] * delta[1][k] + delta[2][k] * delta[2][k])
                    .sqrt();
            let error = current - length[k];
            let w = wa[k] + wb[k];
            let active = R::active(error) && w > 0.0;
            degenerate |= active && current <= DIRECTION_EPSILON;
            scale[k] = if active && current > DIRECTION_EPSILON {
                error / (current * w)
            } else {
                0.0
            };
            let magnitude = if active { R::violation(error) } else { 0.0 };
            largest[k] = if magnitude > largest[k] {
                magnitude
            } else {
                largest[k]
            };
        }
        if degenerate {
            // Rare: coincident particles need the fallback direction; redo one by one.
            for c in chunk {
                project_pair_violation::<R>(c, pos, inv_mass);
            }
            continue;
        }
        for k in 0..LANES {
            let c = &chunk[k];
            let correction = DVec3::new(delta[0][k], delta[1][k], delta[2][k]) * scale[k];
            pos[c.a as usize] -= correction * wa[k];
            pos[c.b as usize] += correction * wb[k];
        }
    }
    let tail = project_in_order::<R, _>(rest, pos, inv_mass, Largest::default());
    largest.into_iter().fold(tail.0, f64::max)
}

/// One sweep batch by batch: large independent batches in lanes (which keep
/// the largest violation, added to `tally` once a batch), the others one by
/// one. Kept out of line, so the one-by-one loop of a small set is not
/// compiled around the lanes' registers.
#[inline(never)]
fn project_batches<R: PairRule, T: Tally>(
    solve: &[PairConstraint],
    batches: &Batches,
    pos: &mut [DVec3],
    inv_mass: &[f64],
    mut tally: T,
) -> T {
    for batch in 0..batches.count() {
        let range = batches.starts[batch] as usize..batches.starts[batch + 1] as usize;
        let constraints = &solve[range];
        if batches.independent(batch) && constraints.len() >= LANES_FROM {
            tally.add(project_independent::<R>(constraints, pos, inv_mass));
        } else {
            tally = project_in_order::<R, T>(constraints, pos, inv_mass, tally);
        }
    }
    tally
}

impl<R: PairRule> PairSet<R> {
    /// One Gauss-Seidel sweep in solve order; returns the tally of its violations.
    #[inline(always)]
    fn sweep<T: Tally>(&self, particles: &mut Particles) -> T {
        let pos: &mut [DVec3] = &mut particles.position;
        let inv_mass: &[f64] = &particles.inv_mass;
        if self.lanes {
            project_batches::<R, T>(&self.solve, &self.batches, pos, inv_mass, T::default())
        } else {
            project_in_order::<R, T>(&self.solve, pos, inv_mass, T::default())
        }
    }

    /// One sweep batch by batch (the large independent batches in lanes),
    /// each violation added to `tally`.
    #[inline(always)]
    pub(crate) fn sweep_batched<T: Tally>(
        &self,
        pos: &mut [DVec3],
        inv_mass: &[f64],
        tally: T,
    ) -> T {
        project_batches::<R, T>(&self.solve, &self.batches, pos, inv_mass, tally)
    }
}

impl<R: PairRule> ConstraintSet for PairSet<R> {
    fn name(&self) -> &'static str {
        R::KIND.name()
    }

    fn len(&self) -> usize {
        self.added.len()
    }

    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        let inv_mass = &particles.inv_mass;
        self.batches = match order {
            ConstraintOrder::Batched => coloring::color(
                self.added.len(),
                particles.len(),
                |p| inv_mass[p as usize] > 0.0,
                |i, f| {
                    f(self.added[i].a);
                    f(self.added[i].b);
                },
            ),
            ConstraintOrder::Sequential | ConstraintOrder::MostViolatedFirst => {
                Batches::sequential(self.added.len())
            }
        };
        self.solve = self
            .batches
            .order
            .iter()
            .map(|&i| self.added[i as usize])
            .collect();
        self.lanes = (0..self.batches.count()).any(|b| {
            self.batches.independent(b)
                && (self.batches.starts[b + 1] - self.batches.starts[b]) as usize >= LANES_FROM
        });
    }

    #[inline(always)]
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        self.sweep::<Largest>(particles).0
    }

    #[inline(always)]
    fn project_all_unmeasured(&mut self, particles: &mut Particles) {
        self.sweep::<Untallied>(particles);
    }

    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let violation = project_pair_violation::<R>(
            &self.solve[index],
            &mut particles.position,
            &particles.inv_mass,
        );
        if violation > 0.0 { violation } else { 0.0 }
    }

    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let c = &self.solve[index];
        let pos = &particles.position;
        let error = (pos[c.a as usize] - pos[c.b as usize]).length() - c.length;
        if R::active(error) {
            R::violation(error)
        } else {
            0.0
        }
    }

    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for c in &self.solve {
            out.push([c.a, c.b]);
        }
    }

    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let pos = &particles.position;
        let inv_mass = &particles.inv_mass;
        let run = |constraints: &[PairConstraint], slots: &mut [DVec3]| -> f64 {
            let mut largest = 0.0f64;
            for (c, slot) in constraints.iter().zip(slots.chunks_exact_mut(2)) {
                let (a, b) = (c.a as usize, c.b as usize);
                let (wa, wb) = (inv_mass[a], inv_mass[b]);
                match pair_correction::<R>(c, pos[a], pos[b], wa + wb) {
                    Some((error, correction)) => {
                        slot[0] = -correction * wa;
                        slot[1] = correction * wb;
                        largest = largest.max(error.abs());
                    }
                    None => {
                        slot[0] = DVec3::ZERO;
                        slot[1] = DVec3::ZERO;
                    }
                }
            }
            largest
        };
        if self.solve.len() >= PARALLEL_THRESHOLD {
            self.solve
                .par_chunks(PARALLEL_CHUNK)
                .zip(out.par_chunks_mut(2 * PARALLEL_CHUNK))
                .map(|(constraints, slots)| run(constraints, slots))
                .reduce(|| 0.0, f64::max)
        } else {
            run(&self.solve, out)
        }
    }
}
