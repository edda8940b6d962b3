//! Deformation damping (`step/deformation.rs`): a damped body moves as a
//! whole as an undamped one does, loses the motion of its members relative
//! to each other, and bad factors are refused.

use quiver_physics::bodies::BodyId;
use quiver_physics::builders::{self, BalloonDesc};
use quiver_physics::{DVec3, ParticleId, PhysicsError, SolverSettings, World, WorldSettings};

fn world() -> World {
    let settings = WorldSettings {
        damping: 0.0,
        solver: SolverSettings {
            substeps: 4,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    World::new(settings, 1.0 / 60.0).expect("world")
}

fn balloon(world: &mut World, damping: f64) -> Vec<ParticleId> {
    let desc = BalloonDesc {
        pressure: 0.9,
        slack: 0.1,
        deformation_damping: damping,
        ..BalloonDesc::new(DVec3::new(0.0, 5.0, 0.0), 0.5, 0.5)
    };
    builders::balloon(world, &desc, None)
        .expect("balloon")
        .particles
}

/// Centre of mass and angular momentum about it, per kilogram (the skin's
/// particles weigh as their shares of its area).
fn motion(w: &World, ids: &[ParticleId]) -> (DVec3, DVec3) {
    let x: Vec<DVec3> = ids.iter().map(|&p| w.position(p).expect("x")).collect();
    let m: Vec<f64> = ids
        .iter()
        .map(|p| 1.0 / w.particles().inverse_masses()[p.index()])
        .collect();
    let total: f64 = m.iter().sum();
    let centre = x.iter().zip(&m).map(|(x, m)| *x * *m).sum::<DVec3>() / total;
    let spin = ids
        .iter()
        .zip(&x)
        .zip(&m)
        .map(|((&p, x), m)| *m * (*x - centre).cross(w.velocity(p).expect("v")))
        .sum::<DVec3>()
        / total;
    (centre, spin)
}

#[test]
fn a_damped_balloon_falls_as_an_undamped_one_and_keeps_its_spin() {
    let (mut free, mut damped) = (world(), world());
    let a = balloon(&mut free, 0.0);
    let b = balloon(&mut damped, 1.0);
    // Thrown sideways and spinning about a tilted axis: a rigid motion, whose
    // momentum and angular momentum the damping keeps.
    let axis = DVec3::new(0.0, 2.0, 1.0);
    for (w, ids) in [(&mut free, &a), (&mut damped, &b)] {
        for &p in ids.iter() {
            let r = w.position(p).expect("skin") - DVec3::new(0.0, 5.0, 0.0);
            w.set_velocity(p, DVec3::X + axis.cross(r))
                .expect("velocity");
        }
    }
    let (_, start_spin) = motion(&damped, &b);
    for _ in 0..30 {
        free.step();
        damped.step();
    }
    let ((free_centre, free_spin), (centre, spin)) = (motion(&free, &a), motion(&damped, &b));
    println!(
        "after 0.5 s: centre {:.2e} m from the undamped one's, spin {:.2e} off (undamped {:.2e})",
        (centre - free_centre).length(),
        (spin - start_spin).length() / start_spin.length(),
        (free_spin - start_spin).length() / start_spin.length(),
    );
    assert!(
        (centre - free_centre).length() < 1e-9,
        "centre {centre} against undamped {free_centre}"
    );
    // The stage keeps the angular momentum (its unit tests); the projections
    // then take from a body held in shape what they take from a rigid one:
    // a free box at 60 Hz × 4 keeps 62.9% of its spin over 5 s
    // (docs/TRADEOFF.md), 95.5% over 0.5 s. The undamped skin, free to
    // bulge, loses less.
    let kept = spin.dot(start_spin) / start_spin.length_squared();
    assert!(
        kept > 0.95,
        "the damped balloon kept {:.1}% of its spin",
        100.0 * kept
    );
}

#[test]
fn a_damped_balloon_stops_wobbling() {
    let (mut free, mut damped) = (world(), world());
    let a = balloon(&mut free, 0.0);
    let b = balloon(&mut damped, 1.0);
    // Every other skin particle kicked outwards, the rest inwards: nothing
    // but deformation.
    for (w, ids) in [(&mut free, &a), (&mut damped, &b)] {
        for (k, &p) in ids.iter().enumerate() {
            let out = (w.position(p).expect("skin") - DVec3::new(0.0, 5.0, 0.0)).normalize();
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            w.set_velocity(p, out * sign).expect("velocity");
        }
    }
    free.step();
    damped.step();
    let wobble = |w: &World, ids: &[ParticleId]| {
        let v: Vec<DVec3> = ids.iter().map(|&p| w.velocity(p).expect("v")).collect();
        let mean = v.iter().copied().sum::<DVec3>() / v.len() as f64;
        v.iter().map(|v| (*v - mean).length()).fold(0.0, f64::max)
    };
    let (left_free, left_damped) = (wobble(&free, &a), wobble(&damped, &b));
    println!("relative speed after a step: free {left_free:.3}, damped {left_damped:.2e} m/s");
    assert!(left_free > 0.1, "the undamped skin should still wobble");
    assert!(left_damped < 1e-2 * left_free);
}

#[test]
fn bad_factors_and_unknown_bodies_are_refused() {
    let mut w = world();
    balloon(&mut w, 0.0);
    for factor in [-0.1, 1.5, f64::NAN] {
        let err = w
            .set_deformation_damping(BodyId(0), factor)
            .expect_err("out of range");
        assert!(
            err.to_string().contains("deformation damping"),
            "{factor}: {err}"
        );
    }
    assert!(matches!(
        w.set_deformation_damping(BodyId(7), 0.5),
        Err(PhysicsError::UnknownHandle { what: "body", .. })
    ));
    w.set_deformation_damping(BodyId(0), 0.5).expect("in range");
    w.set_deformation_damping(BodyId(0), 0.0)
        .expect("off again");
}
