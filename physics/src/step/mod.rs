//! One step of the world, as named stages, each in its own file and timed when
//! the caller hands in a clock:
//!
//! 1. [`forces`]: gravity, external forces and springs into an acceleration;
//! 2. [`integrate`]: Verlet with the seed's implicit damping;
//! 3. `collide`: swept tests against static colliders and this substep's contacts
//!    (skipped when the scene has nothing that collides);
//! 4. [`solve`]: constraint projection (Gauss-Seidel, Jacobi or most-violated-first),
//!    then the contacts' restitution pass, then `deformation`: the damping of
//!    the bodies given one (their members' motion relative to each other).
//!
//! With substeps the four run `substeps` times with `h = dt / substeps`,
//! over the awake particles only when some sleep; after them, islands that
//! rest go to sleep (`crate::sleep`).

pub(crate) mod collide;
pub(crate) mod deformation;
pub mod forces;
pub mod integrate;
mod jacobi;
pub mod solve;

pub(crate) use jacobi::JacobiLayout;

/// A source of monotonic time, in nanoseconds, handed in by the caller: the
/// engine itself reads no clock, so a step is deterministic and testable.
pub trait StageClock {
    fn now_ns(&self) -> u64;
}

/// Time spent in each stage of one step (summed over substeps), in nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageTimings {
    pub forces_ns: u64,
    pub integrate_ns: u64,
    pub collide_ns: u64,
    pub solve_ns: u64,
    /// Rest, islands and falling asleep, once a step.
    pub sleep_ns: u64,
}

impl StageTimings {
    pub fn total_ns(&self) -> u64 {
        self.forces_ns + self.integrate_ns + self.collide_ns + self.solve_ns + self.sleep_ns
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Constraint iterations run, summed over substeps.
    pub iterations: u32,
    /// The largest violation met in the final iteration of the final substep (m).
    /// After an early stop this is below the tolerance.
    pub max_violation: f64,
    /// Whether every substep reached the tolerance before running out of iterations.
    /// With tolerance 0 the solver never stops early (every iteration runs): then
    /// true only when the last iteration met no violation at all.
    pub converged: bool,
    /// Per-stage times, when the step was given a clock.
    pub timings: Option<StageTimings>,
    /// Particles awake and asleep at the end of the step (they add up to
    /// the world's particles; immovable ones count as awake).
    pub awake: u32,
    pub asleep: u32,
}

/// Times `f` into `slot` when a clock is present.
#[inline]
pub(crate) fn timed<T>(clock: Option<&dyn StageClock>, slot: &mut u64, f: impl FnOnce() -> T) -> T {
    match clock {
        Some(clock) => {
            let start = clock.now_ns();
            let out = f();
            *slot += clock.now_ns().saturating_sub(start);
            out
        }
        None => f(),
    }
}
