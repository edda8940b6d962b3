//! Stage 3: constraint projection, iterated.
//!
//! The seed's method is Gauss-Seidel: constraints enforced in cascade, each
//! seeing the ones before it, until the largest violation is below the
//! tolerance or the iteration budget runs out (soft real time: "never mind,
//! next frames will fix it"). Variants: the most violated constraint first, and
//! a Jacobi solver whose corrections are all computed from the same positions
//! (parallel, converges slower per iteration).
//!
//! Tolerance 0 means every iteration runs (a predictable cost), so nothing
//! asks for the violation of an iteration before the last: a Gauss-Seidel
//! cascade sweeps those with the projections alone and measures only the last
//! one, for the step's report.

use crate::constraints::{ConstraintStore, Lone, SweepPlan};
use crate::particles::Particles;
use crate::settings::{ConstraintOrder, SolverKind, SolverSettings};

use super::JacobiLayout;

/// What one substep's solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveOutcome {
    pub iterations: u32,
    pub max_violation: f64,
    pub converged: bool,
}

/// A solve with no constraint: nothing to do, nothing violated.
const NOTHING_TO_SOLVE: SolveOutcome = SolveOutcome {
    iterations: 0,
    max_violation: 0.0,
    converged: true,
};

/// Runs up to `settings.iterations` iterations.
pub(crate) fn run(
    constraints: &mut ConstraintStore,
    particles: &mut Particles,
    settings: &SolverSettings,
    jacobi: &mut JacobiLayout,
) -> SolveOutcome {
    let cascade = settings.solver == SolverKind::GaussSeidel
        && settings.order != ConstraintOrder::MostViolatedFirst;
    if cascade {
        // Nothing, or static contacts alone, needs no plan.
        match constraints.lone() {
            Lone::Nothing => return NOTHING_TO_SOLVE,
            Lone::Statics(statics) if settings.tolerance == 0.0 && settings.iterations > 0 => {
                let largest = statics.cascade(particles, settings.iterations);
                return SolveOutcome {
                    iterations: settings.iterations,
                    max_violation: largest,
                    converged: largest <= 0.0,
                };
            }
            _ => {}
        }
        // The kinds present are found once; every iteration sweeps only those.
        return constraints.with_plan(|plan| {
            if plan.is_empty() {
                NOTHING_TO_SOLVE
            } else if settings.tolerance == 0.0 {
                cascade_to_the_end(plan, particles, settings.iterations)
            } else {
                to_tolerance(settings, || plan.sweep(particles))
            }
        });
    }
    if constraints.is_empty() {
        return NOTHING_TO_SOLVE;
    }
    match settings.solver {
        SolverKind::Jacobi => to_tolerance(settings, || {
            jacobi.iterate(constraints, particles, settings.relaxation)
        }),
        SolverKind::GaussSeidel => {
            to_tolerance(settings, || most_violated_first(constraints, particles))
        }
    }
}

/// Runs `iteration` (which returns the largest violation it met) until that
/// is within the tolerance or the budget is spent.
fn to_tolerance(settings: &SolverSettings, mut iteration: impl FnMut() -> f64) -> SolveOutcome {
    let mut outcome = SolveOutcome {
        iterations: 0,
        max_violation: 0.0,
        converged: false,
    };
    for _ in 0..settings.iterations {
        let largest = iteration();
        outcome.iterations += 1;
        outcome.max_violation = largest;
        outcome.converged = largest <= settings.tolerance;
        // Tolerance 0 never stops early: every iteration runs.
        if outcome.converged && settings.tolerance > 0.0 {
            break;
        }
    }
    outcome
}

/// Gauss-Seidel cascades with tolerance 0: no early stop to test, so every
/// iteration runs and only the last one's largest violation (for the report)
/// is measured; the ones before it are projections alone.
fn cascade_to_the_end(
    plan: &mut SweepPlan<'_>,
    particles: &mut Particles,
    iterations: u32,
) -> SolveOutcome {
    if iterations == 0 {
        return SolveOutcome {
            iterations: 0,
            max_violation: 0.0,
            converged: false,
        };
    }
    let largest = plan.cascade(particles, iterations);
    SolveOutcome {
        iterations,
        max_violation: largest,
        converged: largest <= 0.0,
    }
}

/// One cascade visiting constraints from the most violated to the least, by
/// their violation at the start of the iteration. Satisfied ones are skipped.
fn most_violated_first(constraints: &mut ConstraintStore, particles: &mut Particles) -> f64 {
    let mut sets: Vec<_> = constraints.sets_mut().collect();
    let mut queue: Vec<(f64, u32, u32)> = Vec::new();
    for (s, set) in sets.iter().enumerate() {
        for i in 0..set.len() {
            let violation = set.violation(i, particles);
            if violation > 0.0 {
                queue.push((violation, s as u32, i as u32));
            }
        }
    }
    // Descending by violation; ties keep kind and index order (deterministic).
    queue.sort_by(|l, r| r.0.total_cmp(&l.0).then(l.1.cmp(&r.1)).then(l.2.cmp(&r.2)));
    let largest = queue.first().map_or(0.0, |q| q.0);
    for &(_, s, i) in &queue {
        sets[s as usize].project_one(i as usize, particles);
    }
    largest
}
