//! Sleeping through the `World` API: the settings, who sleeps, waking by
//! hand, and the step of a world in which everything sleeps. What sleeping
//! is and how the step skips sleepers: `crate::sleep`.

use super::World;
use crate::error::PhysicsError;
use crate::particles::ParticleId;
use crate::sleep::SleepSettings;
use crate::step::StepReport;

impl World {
    pub fn sleep_settings(&self) -> &SleepSettings {
        &self.sleep.settings
    }

    /// Changes when islands sleep; turning sleeping off wakes them all.
    pub fn set_sleep_settings(&mut self, settings: SleepSettings) -> Result<(), PhysicsError> {
        settings.validate()?;
        self.sleep.settings = settings;
        if !settings.enabled {
            self.wake_all();
        }
        Ok(())
    }

    /// Whether particle `id` sleeps.
    pub fn is_asleep(&self, id: ParticleId) -> Result<bool, PhysicsError> {
        Ok(self.sleep.is_asleep(self.particles.check(id)?))
    }

    /// How many particles sleep.
    pub fn asleep_count(&self) -> usize {
        self.sleep.asleep()
    }

    /// Wakes the island particle `id` sleeps in (nothing if it is awake).
    pub fn wake(&mut self, id: ParticleId) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        self.wake_index(i);
        Ok(())
    }

    /// Wakes every sleeping island.
    pub fn wake_all(&mut self) {
        self.sleep.wake_all(&mut self.particles);
    }

    /// Lets particle `id` sleep with its island (the default) or keeps it, and
    /// so its whole island, awake: a player's avatar, say, whose contacts are
    /// asked about every tick.
    pub fn set_can_sleep(&mut self, id: ParticleId, can_sleep: bool) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        self.sleep.set_can_sleep(i, self.particles.len(), can_sleep);
        if !can_sleep {
            self.wake_index(i);
        }
        Ok(())
    }

    /// Wakes particle `i`'s island: something was done to it.
    pub(crate) fn wake_index(&mut self, i: usize) {
        self.sleep.wake_particle(&mut self.particles, i);
    }

    /// Wakes the islands of `ids` (a constraint now joins them).
    pub(crate) fn wake_each(&mut self, ids: &[u32]) {
        ids.iter().for_each(|&i| self.wake_index(i as usize));
    }

    /// Particle `i` was put somewhere by hand: its island wakes, and so does
    /// any sleeping island it was put against.
    pub(crate) fn wake_moved(&mut self, i: usize) {
        self.wake_index(i);
        self.sleep.wake_near(
            &mut self.particles,
            &self.bodies,
            self.collision.members(),
            self.collision.settings.margin,
            i,
        );
    }

    /// Whether some particles sleep and no movable one is awake.
    pub(super) fn everything_asleep(&mut self) -> bool {
        self.sleep
            .everything_asleep(&self.particles, self.collision.members())
    }

    /// A step in which every movable particle sleeps: time passes, nothing
    /// moves, nothing is solved.
    pub(super) fn step_asleep(&mut self) -> StepReport {
        if let Some(forces) = &mut self.external_force {
            forces.iter_mut().for_each(|f| *f = glam::DVec3::ZERO);
        }
        self.time += self.dt;
        self.steps += 1;
        let mut report = StepReport {
            converged: true,
            ..StepReport::default()
        };
        self.count_sleepers(&mut report);
        report
    }

    pub(super) fn count_sleepers(&self, report: &mut StepReport) {
        let asleep = self.sleep.asleep();
        report.asleep = asleep as u32;
        report.awake = (self.particles.len() - asleep) as u32;
    }
}
