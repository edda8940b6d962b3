//! [`World`]: the particles, the constraints and springs a scene uses, and the
//! settings; the one object every stage, tool and test drives.

mod bodies;
mod build;
mod collision;
mod dt_change;
mod sleep;
mod state;

use glam::DVec3;

use crate::bodies::BodySet;
use crate::collision::detect::CollisionState;
use crate::constraints::ConstraintStore;
use crate::error::PhysicsError;
use crate::particles::{MAX_PARTICLES, ParticleDesc, ParticleId, Particles};
use crate::settings::{WorldSettings, validate_dt};
use crate::sleep::Sleep;
use crate::springs::SpringSet;
use crate::step::deformation::{self, Damped};
use crate::step::{
    self, JacobiLayout, StageClock, StageTimings, StepReport, collide, forces, integrate,
};

pub use collision::ColliderId;
use dt_change::Applied;
pub use state::Energy;

/// A particle world stepped at a fixed `dt`.
///
/// Velocity is implicit in `(position, previous)`: `v = (p - p_old) / h` with
/// `h = dt / substeps`. Only [`World::set_dt`] and [`World::set_solver`] change
/// `h`, and both rewrite every previous position (`dt_change.rs`) so that the
/// motion goes on as it was.
#[derive(Debug)]
pub struct World {
    pub(crate) particles: Particles,
    pub(crate) constraints: ConstraintStore,
    pub(crate) springs: Option<SpringSet>,
    /// Forces for the next step only (N); present once any force was applied.
    pub(crate) external_force: Option<Vec<DVec3>>,
    pub(crate) settings: WorldSettings,
    pub(crate) collision: CollisionState,
    pub(crate) bodies: BodySet,
    pub(crate) sleep: Sleep,
    dt: f64,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    /// Solve orders, Jacobi layout and spring clamps are valid.
    prepared: bool,
    accel: Vec<DVec3>,
    /// What the integrator applied in the last substep, for the dt change.
    applied: Applied,
    jacobi: JacobiLayout,
    /// `(damping, h, (1 - damping)^h)` of the last step: the velocity factor,
    /// recomputed (a `powf`) only when damping or the substep changes.
    keep: (f64, f64, f64),
    /// The bodies whose deformation is damped (`step/deformation.rs`).
    pub(crate) deformation: Vec<Damped>,
}

impl World {
    /// An empty world. Fails on invalid settings or `dt`.
    pub fn new(settings: WorldSettings, dt: f64) -> Result<Self, PhysicsError> {
        settings.validate()?;
        validate_dt(dt)?;
        Ok(Self {
            particles: Particles::default(),
            constraints: ConstraintStore::default(),
            springs: None,
            external_force: None,
            settings,
            collision: CollisionState::default(),
            bodies: BodySet::default(),
            sleep: Sleep::default(),
            dt,
            time: 0.0,
            steps: 0,
            prepared: false,
            accel: Vec::new(),
            applied: Applied::Uniform(settings.gravity),
            jacobi: JacobiLayout::default(),
            keep: (f64::NAN, f64::NAN, f64::NAN),
            deformation: Vec::new(),
        })
    }

    pub fn settings(&self) -> &WorldSettings {
        &self.settings
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The integration step `h = dt / substeps`.
    pub fn substep_dt(&self) -> f64 {
        self.dt / f64::from(self.settings.solver.substeps)
    }

    /// Simulated time: the sum of the `dt` of every step taken.
    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn step_count(&self) -> u64 {
        self.steps
    }

    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    pub fn constraints(&self) -> &ConstraintStore {
        &self.constraints
    }

    pub fn springs(&self) -> Option<&SpringSet> {
        self.springs.as_ref()
    }

    /// Adds a particle. Its velocity is stored so that a constant acceleration
    /// (gravity) is integrated exactly from the first step.
    pub fn add_particle(&mut self, desc: ParticleDesc) -> Result<ParticleId, PhysicsError> {
        desc.validate()?;
        if self.particles.len() >= MAX_PARTICLES {
            return Err(PhysicsError::TooMany {
                what: "particles",
                limit: MAX_PARTICLES,
            });
        }
        let h = self.substep_dt();
        let id = self.particles.push(&desc, h, self.settings.gravity);
        if let Some(forces) = &mut self.external_force {
            forces.push(DVec3::ZERO);
        }
        self.grow_collision_arrays();
        self.invalidate();
        Ok(id)
    }

    /// Changes gravity; every sleeping island wakes under it.
    pub fn set_gravity(&mut self, gravity: DVec3) -> Result<(), PhysicsError> {
        let mut settings = self.settings;
        settings.gravity = gravity;
        settings.validate()?;
        self.settings = settings;
        self.wake_all();
        Ok(())
    }

    pub fn set_damping(&mut self, damping: f64) -> Result<(), PhysicsError> {
        let mut settings = self.settings;
        settings.damping = damping;
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// Marks solve orders and derived data stale; rebuilt before the next solve.
    pub(crate) fn invalidate(&mut self) {
        self.prepared = false;
        self.jacobi.invalidate();
    }

    /// Rebuilds what [`World::invalidate`] marked stale, if anything.
    #[inline]
    fn prepare(&mut self) {
        if !self.prepared {
            self.rebuild();
        }
    }

    fn rebuild(&mut self) {
        let order = self.settings.solver.order;
        for set in self.constraints.sets_mut() {
            set.prepare(&self.particles, order);
        }
        let h = self.substep_dt();
        if let Some(springs) = &mut self.springs {
            springs.prepare(&self.particles.inv_mass, h);
        }
        self.collision.prepare(
            &self.particles,
            &mut self.constraints,
            self.springs.as_ref(),
            &self.bodies,
        );
        self.sleep.prepare(&self.particles, &self.bodies);
        self.jacobi.invalidate();
        self.prepared = true;
    }

    /// Advances the world by `dt`.
    pub fn step(&mut self) -> StepReport {
        self.step_inner(None)
    }

    /// Advances the world by `dt`, timing each stage with `clock`.
    pub fn step_timed(&mut self, clock: &dyn StageClock) -> StepReport {
        self.step_inner(Some(clock))
    }

    fn step_inner(&mut self, clock: Option<&dyn StageClock>) -> StepReport {
        self.prepare();
        if self.everything_asleep() {
            return self.step_asleep();
        }
        self.sleep
            .begin_step(&mut self.particles, self.collision.members());
        let solver = self.settings.solver;
        let h = self.substep_dt();
        let keep = self.velocity_factor(h);
        let gravity = self.settings.gravity;
        let mut timings = StageTimings::default();
        let mut report = StepReport {
            converged: true,
            ..StepReport::default()
        };
        for _ in 0..solver.substeps {
            let has_accel = step::timed(clock, &mut timings.forces_ns, || {
                forces::accumulate(
                    &self.particles,
                    gravity,
                    self.external_force.as_deref(),
                    self.springs.as_ref(),
                    h,
                    &mut self.accel,
                )
            });
            self.applied = if has_accel {
                Applied::PerParticle
            } else {
                Applied::Uniform(gravity)
            };
            step::timed(clock, &mut timings.integrate_ns, || {
                let accel = has_accel.then_some(self.accel.as_slice());
                let only = self.sleep.awake();
                integrate::verlet(&mut self.particles, h, keep, gravity, accel, only);
            });
            if collide::needed(&self.collision, &self.constraints) {
                step::timed(clock, &mut timings.collide_ns, || {
                    self.sleep.wake_touched(
                        &mut self.particles,
                        &self.bodies,
                        self.collision.members(),
                        self.collision.settings.margin,
                    );
                    collide::detect(
                        &mut self.particles,
                        &mut self.collision,
                        self.sleep.awake_members(),
                        &mut self.constraints,
                        solver.order,
                        gravity,
                        h,
                    );
                });
                self.jacobi.invalidate();
            }
            let outcome = step::timed(clock, &mut timings.solve_ns, || {
                step::solve::run(
                    &mut self.constraints,
                    &mut self.particles,
                    &solver,
                    &mut self.jacobi,
                )
            });
            if collide::needed(&self.collision, &self.constraints) {
                collide::restitution(&mut self.particles, &self.collision, &self.constraints, h);
            }
            if !self.deformation.is_empty() {
                deformation::damp(&mut self.particles, &mut self.deformation);
            }
            report.iterations += outcome.iterations;
            report.max_violation = outcome.max_violation;
            report.converged &= outcome.converged;
        }
        self.sleep.end_step(&mut self.particles);
        if let Some(forces) = &mut self.external_force {
            forces.iter_mut().for_each(|f| *f = DVec3::ZERO);
        }
        if !self.bodies.rigid.is_empty() {
            self.recover_poses();
        }
        self.time += self.dt;
        self.steps += 1;
        step::timed(clock, &mut timings.sleep_ns, || {
            let parts = crate::sleep::WorldParts {
                constraints: &self.constraints,
                springs: self.springs.as_ref(),
                bodies: &self.bodies,
                members: self.collision.members(),
                margin: self.collision.settings.margin,
            };
            self.sleep.settle(&mut self.particles, &parts, self.dt);
        });
        self.count_sleepers(&mut report);
        report.timings = clock.map(|_| timings);
        report
    }

    /// The per-substep velocity factor for the current damping and `h`, kept
    /// from the last step while neither changed.
    fn velocity_factor(&mut self, h: f64) -> f64 {
        let damping = self.settings.damping;
        let (d, last_h, keep) = self.keep;
        if d == damping && last_h == h {
            return keep;
        }
        let keep = integrate::velocity_factor(damping, h);
        self.keep = (damping, h, keep);
        keep
    }

    /// Runs `iterations` Gauss-Seidel sweeps of the constraints alone (no
    /// integration, no time passes) and returns the largest violation met in the
    /// last one. For settling a scene, and for inspecting convergence.
    pub fn relax(&mut self, iterations: u32) -> f64 {
        self.prepare();
        let particles = &mut self.particles;
        self.constraints.with_plan(|plan| {
            let mut largest = 0.0;
            for _ in 0..iterations {
                largest = plan.sweep(particles);
            }
            largest
        })
    }

    /// The largest violation of any constraint now, in metres.
    pub fn max_violation(&mut self) -> f64 {
        self.prepare();
        self.constraints.max_violation(&self.particles)
    }
}
