//! Angle limits: the angle at `b` between the arms `b→a` and `b→c` stays in
//! `[min, max]` ("elbows that do not bend backwards").
//!
//! Derivation. With `u = a - b`, `v = c - b`, `θ = acos(û·v̂)`, the gradients are
//! `∇_a θ = -(v̂ - cosθ û) / (|u| sinθ)`, `∇_c θ = -(û - cosθ v̂) / (|v| sinθ)`,
//! `∇_b θ = -(∇_a θ + ∇_c θ)` (θ is unchanged by translating all three). To move
//! θ by `-C` (`C = θ - clamp(θ, min, max)`) with the least `Σ m_i |d_i|²`, the
//! Lagrange conditions give `d_i = -λ w_i ∇_i θ`, and the linearised constraint
//! `Σ ∇_i θ · d_i = -C` gives `λ = C / Σ w_i |∇_i θ|²` (`|∇_a θ| = 1/|u|`,
//! `|∇_c θ| = 1/|v|`). That closed form is exact to first order only; θ is not
//! linear in the positions, so one projection iterates it (at most
//! [`NEWTON_ROUNDS`] times) towards the true minimiser, the KKT point
//! `x = p - λ W ∇θ(x)` with `θ(x)` on the violated bound: each round linearises θ
//! at the current `x` but keeps the displacement measured from the original `p`
//! (`λ = (C(x) + ∇θ(x)·(p - x)) / Σ w_i |∇_i θ(x)|²`, Lagrange-Newton). Merely
//! re-projecting from the displaced positions would also end on the bound, but
//! up to 17% above the least `Σ m_i |d_i|²` for a 55° correction. The bound is
//! the one violated at the start (an overshoot into the range does not stop the
//! projection short of it). That iteration converges linearly, so from the round
//! where its error stops halving, and in the last [`FEASIBILITY_ROUNDS`] rounds,
//! it re-projects from the current positions instead (Newton on `C` alone,
//! quadratic, the engine's original rule); either way the loop ends
//! once `|C| < 1e-12` rad, so a lone angle constraint is satisfied after one
//! projection. At `sinθ = 0` (arms folded or
//! straight) the gradient direction is undefined; the bend is then made in a
//! deterministic direction perpendicular to `u`.

use glam::DVec3;

use super::coloring::{self, Batches};
use super::{ConstraintKind, ConstraintSet, JacobiSlots};
use crate::math::DIRECTION_EPSILON;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

pub const NEWTON_ROUNDS: usize = 24;
/// The last rounds of a projection that only seek feasibility (see the module doc).
pub const FEASIBILITY_ROUNDS: usize = 4;
const ANGLE_EPSILON: f64 = 1.0e-12;

/// The angle at `b` between `b→a` and `b→c` within `[min, max]` radians (0 to π).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleConstraint {
    pub a: u32,
    pub b: u32,
    pub c: u32,
    pub min: f64,
    pub max: f64,
}

#[derive(Debug, Default)]
pub struct AngleSet {
    pub(crate) items: Vec<AngleConstraint>,
    batches: Batches,
}

impl AngleSet {
    pub fn constraints(&self) -> &[AngleConstraint] {
        &self.items
    }
}

/// The current angle and arm lengths, or `None` when an arm has zero length.
#[inline]
fn measure(pa: DVec3, pb: DVec3, pc: DVec3) -> Option<(f64, f64, f64, DVec3, DVec3)> {
    let (u, v) = (pa - pb, pc - pb);
    let (lu, lv) = (u.length(), v.length());
    if lu <= DIRECTION_EPSILON || lv <= DIRECTION_EPSILON {
        return None;
    }
    let (uh, vh) = (u / lu, v / lv);
    let cos = uh.dot(vh).clamp(-1.0, 1.0);
    Some((cos.acos(), lu, lv, uh, vh))
}

/// Violation in metres: the angular error times the shorter arm.
fn violation_of(c: &AngleConstraint, pos: &[DVec3]) -> f64 {
    match measure(pos[c.a as usize], pos[c.b as usize], pos[c.c as usize]) {
        Some((theta, lu, lv, _, _)) => (theta - theta.clamp(c.min, c.max)).abs() * lu.min(lv),
        None => 0.0,
    }
}

/// The displacements of a, b, c that enforce `c` from these positions.
fn displacements(c: &AngleConstraint, pos: [DVec3; 3], w: [f64; 3]) -> ([DVec3; 3], f64) {
    // The minimal (anchored) solve, unless it strays further than a plain
    // re-projection ever moves a particle (the arc of the error on the longer
    // arm, twice over): then the bounded re-projection alone.
    let (d, violation) = solve(c, pos, w, true);
    let limit = match measure(pos[0], pos[1], pos[2]) {
        Some((theta, lu, lv, _, _)) => {
            2.0 * (theta - theta.clamp(c.min, c.max)).abs() * lu.max(lv) + 1.0e-12
        }
        None => 0.0,
    };
    if d.iter().all(|x| x.length() <= limit) {
        (d, violation)
    } else {
        solve(c, pos, w, false)
    }
}

/// Newton rounds; `anchor` allows the minimal-displacement rounds.
fn solve(c: &AngleConstraint, pos: [DVec3; 3], w: [f64; 3], anchor: bool) -> ([DVec3; 3], f64) {
    let mut p = pos;
    let mut violation = 0.0;
    let mut bound = 0.0;
    let mut previous_error = f64::INFINITY;
    for round in 0..NEWTON_ROUNDS {
        let Some((theta, lu, lv, uh, vh)) = measure(p[0], p[1], p[2]) else {
            break;
        };
        if round == 0 {
            bound = theta.clamp(c.min, c.max);
            violation = (theta - bound).abs() * lu.min(lv);
        }
        let error = theta - bound;
        if error.abs() < ANGLE_EPSILON {
            break;
        }
        let sin = theta.sin();
        let (grad_a, grad_c) = if sin > 1.0e-9 {
            let cos = theta.cos();
            (-(vh - uh * cos) / (lu * sin), -(uh - vh * cos) / (lv * sin))
        } else {
            // Folded (θ = 0: open by moving a and c apart) or straight (θ = π:
            // bend by moving a and c the same way), along a fixed perpendicular.
            let e = uh.any_orthonormal_vector();
            if theta < 1.0 {
                (-e / lu, e / lv)
            } else {
                (-e / lu, -e / lv)
            }
        };
        let grad_b = -(grad_a + grad_c);
        let denominator = w[0] * grad_a.length_squared()
            + w[1] * grad_b.length_squared()
            + w[2] * grad_c.length_squared();
        if denominator <= 0.0 || !denominator.is_finite() {
            break;
        }
        // Minimal-displacement rounds re-linearise about the original positions;
        // the final rounds (or once the error stops halving) about the current ones.
        let anchored = anchor
            && round + FEASIBILITY_ROUNDS < NEWTON_ROUNDS
            && error.abs() < 0.5 * previous_error.abs();
        previous_error = if anchored { error } else { 0.0 };
        let from = if anchored { pos } else { p };
        let lambda = (error
            + grad_a.dot(from[0] - p[0])
            + grad_b.dot(from[1] - p[1])
            + grad_c.dot(from[2] - p[2]))
            / denominator;
        let next = [
            from[0] - grad_a * (lambda * w[0]),
            from[1] - grad_b * (lambda * w[1]),
            from[2] - grad_c * (lambda * w[2]),
        ];
        // A Newton round that diverges (an arm collapsing to a point) keeps the
        // last finite positions: never NaN out of a projection.
        if !next.iter().all(|q| q.is_finite()) {
            break;
        }
        // Trust region: one round moves no particle further than the arc of at
        // most a quarter radian on the shorter arm. The linear step is only good
        // for small errors; where the angle barely depends on a particle (b near
        // the circle through a and c) it would be enormous.
        // (Anchored rounds are checked as a whole by `displacements` instead.)
        let cap = error.abs().min(0.25) * lu.min(lv);
        let step = (0..3)
            .map(|k| (next[k] - p[k]).length())
            .fold(0.0, f64::max);
        if !anchored && step > cap {
            let scale = cap / step;
            for k in 0..3 {
                p[k] += (next[k] - p[k]) * scale;
            }
        } else {
            p = next;
        }
    }
    ([p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]], violation)
}

#[inline]
fn gather(c: &AngleConstraint, particles: &Particles) -> ([DVec3; 3], [f64; 3]) {
    let (a, b, cc) = (c.a as usize, c.b as usize, c.c as usize);
    let pos = &particles.position;
    let w = &particles.inv_mass;
    ([pos[a], pos[b], pos[cc]], [w[a], w[b], w[cc]])
}

fn project_angle(c: &AngleConstraint, particles: &mut Particles) -> f64 {
    let (pos, w) = gather(c, particles);
    if violation_of(c, &particles.position) == 0.0 {
        return 0.0;
    }
    let (d, violation) = displacements(c, pos, w);
    particles.position[c.a as usize] += d[0];
    particles.position[c.b as usize] += d[1];
    particles.position[c.c as usize] += d[2];
    violation
}

impl ConstraintSet for AngleSet {
    fn name(&self) -> &'static str {
        ConstraintKind::Angle.name()
    }
    fn len(&self) -> usize {
        self.items.len()
    }
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        let inv_mass = &particles.inv_mass;
        self.batches = match order {
            ConstraintOrder::Batched => coloring::color(
                self.items.len(),
                particles.len(),
                |p| inv_mass[p as usize] > 0.0,
                |i, f| {
                    f(self.items[i].a);
                    f(self.items[i].b);
                    f(self.items[i].c);
                },
            ),
            _ => Batches::sequential(self.items.len()),
        };
    }
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        for &i in &self.batches.order {
            largest = largest.max(project_angle(&self.items[i as usize], particles));
        }
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        project_angle(&self.items[self.batches.order[index] as usize], particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        violation_of(
            &self.items[self.batches.order[index] as usize],
            &particles.position,
        )
    }
    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for &i in &self.batches.order {
            let c = &self.items[i as usize];
            out.push([c.a, c.b, c.c]);
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut largest = 0.0f64;
        for (&i, slot) in self.batches.order.iter().zip(out.chunks_exact_mut(3)) {
            let c = &self.items[i as usize];
            let (pos, w) = gather(c, particles);
            let (d, violation) = displacements(c, pos, w);
            slot.copy_from_slice(&d);
            largest = largest.max(violation);
        }
        largest
    }
}
