//! `rope-bridge` stripped to exactly what it needs: Verlet with the scene's
//! damping under gravity, then Gauss-Seidel sweeps over its rods (`distance`)
//! and ropes (`max_distance`), in the engine's solve order and with the
//! engine's arithmetic, so the result is bit-identical to `World::step` (tested
//! in `tests/tests/pay_for_use.rs`). No collision, springs, forces, bodies,
//! Jacobi or timing: nothing else exists here. The yardstick of the
//! `pay_for_use` bench and of `examples/rope_bridge_steps.rs`: what the engine
//! costs beyond the loop a rope needs.

use quiver_physics::constraints::PairConstraint;
use quiver_physics::step::integrate;
use quiver_physics::{DVec3, World};
use quiver_scene::library;

/// The built-in `rope-bridge` after `steps` steps of the engine (at least one,
/// so its solve order is built; 60 takes it into its swing, ropes taut),
/// with sleeping off: the stripped loop steps every particle every step.
pub fn rope_bridge_after(steps: usize) -> World {
    let scene = library::load_scene("rope-bridge").expect("built-in scene");
    let mut world = scene.build().expect("scene builds");
    world
        .set_sleep_settings(quiver_physics::SleepSettings::off())
        .expect("valid settings");
    for _ in 0..steps.max(1) {
        world.step();
    }
    world
}

#[derive(Debug, Clone)]
pub struct BareRope {
    pos: Vec<DVec3>,
    prev: Vec<DVec3>,
    inv_mass: Vec<f64>,
    rods: Vec<PairConstraint>,
    ropes: Vec<PairConstraint>,
    pull: DVec3,
    keep: f64,
    iterations: u32,
}

impl BareRope {
    /// The rope's state and constraints, copied out of a world that has
    /// stepped at least once (so its solve order is built). One substep only.
    pub fn from_world(world: &World) -> BareRope {
        let settings = world.settings();
        assert_eq!(settings.solver.substeps, 1, "the bare loop has no substeps");
        let h = world.substep_dt();
        let store = world.constraints();
        let particles = world.particles();
        BareRope {
            pos: particles.positions().to_vec(),
            prev: particles.previous_positions().to_vec(),
            inv_mass: particles.inverse_masses().to_vec(),
            rods: store
                .distance
                .as_ref()
                .map(|s| s.solve_order().to_vec())
                .unwrap_or_default(),
            ropes: store
                .max_distance
                .as_ref()
                .map(|s| s.solve_order().to_vec())
                .unwrap_or_default(),
            pull: settings.gravity * (h * h),
            keep: integrate::velocity_factor(settings.damping, h),
            iterations: settings.solver.iterations,
        }
    }

    pub fn positions(&self) -> &[DVec3] {
        &self.pos
    }

    pub fn step(&mut self) {
        for i in 0..self.pos.len() {
            let now = self.pos[i];
            if self.inv_mass[i] != 0.0 {
                self.pos[i] = now + (now - self.prev[i]) * self.keep + self.pull;
            }
            self.prev[i] = now;
        }
        // One length for both arrays, as the engine's solve takes them, so
        // one bounds check covers a particle's position and mass.
        let inv_mass = &self.inv_mass[..self.pos.len()];
        for _ in 0..self.iterations {
            for c in &self.rods {
                project(c, &mut self.pos, inv_mass, false);
            }
            for c in &self.ropes {
                project(c, &mut self.pos, inv_mass, true);
            }
        }
    }
}

/// `|a - b| = L` (or `<= L` when `at_most`), mass-weighted.
#[inline(always)]
fn project(c: &PairConstraint, pos: &mut [DVec3], inv_mass: &[f64], at_most: bool) {
    let (a, b) = (c.a as usize, c.b as usize);
    let (wa, wb) = (inv_mass[a], inv_mass[b]);
    let w = wa + wb;
    let delta = pos[a] - pos[b];
    let length = delta.length();
    let error = length - c.length;
    if (at_most && error <= 0.0) || w == 0.0 {
        return;
    }
    let correction = if length > 1.0e-12 {
        delta * (error / (length * w))
    } else {
        DVec3::X * (error / w)
    };
    pos[a] -= correction * wa;
    pos[b] += correction * wb;
}
