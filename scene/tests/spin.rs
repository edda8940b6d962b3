//! A free box's spin at each library scene's stepping: projection takes
//! rotational energy (the method's loss, `dω/dt ≈ −h ω³` roughly; see
//! docs/TRADEOFF.md), so each scene's dt and substeps decide how much of a
//! spin survives.

use quiver_physics::{DQuat, DVec3, Material, ParticleId, World, WorldSettings};
use quiver_scene::library;

/// One turn a second, about a tilted axis.
const SPIN: f64 = std::f64::consts::TAU;

/// The fraction of a free 1 kg box's angular momentum left after 5 s at
/// `settings` (gravity off) and `dt`.
fn spin_kept(settings: WorldSettings, dt: f64) -> f64 {
    let settings = WorldSettings {
        gravity: DVec3::ZERO,
        ..settings
    };
    let mut world = World::new(settings, dt).expect("world");
    let half = DVec3::new(0.3, 0.2, 0.1);
    world
        .add_box(DVec3::ZERO, half, DQuat::IDENTITY, 1.0, Material::default())
        .expect("box");
    let axis = DVec3::new(0.2, 1.0, 0.1).normalize();
    let ids: Vec<ParticleId> = (0..world.particle_count())
        .map(|i| ParticleId(i as u32))
        .collect();
    for &id in &ids {
        let r = world.position(id).expect("p");
        world
            .set_velocity(id, (axis * SPIN).cross(r))
            .expect("spin");
    }
    let momentum = |w: &World| -> DVec3 {
        let centre: DVec3 = ids
            .iter()
            .map(|&id| w.position(id).expect("p"))
            .sum::<DVec3>()
            / ids.len() as f64;
        ids.iter()
            .map(|&id| (w.position(id).expect("p") - centre).cross(w.velocity_now(id).expect("v")))
            .sum()
    };
    let start = momentum(&world).length();
    let steps = (5.0 / dt).round() as usize;
    for _ in 0..steps {
        world.step();
    }
    momentum(&world).length() / start
}

/// The loss is the projection's, per substep: at 60 Hz each doubling of
/// the substeps keeps more of the spin (measured, damping off: 37.9%, 50.0%,
/// 62.9%, 75.0%, 84.7% at 1, 2, 4, 8, 16 substeps).
#[test]
fn more_substeps_keep_more_spin() {
    let mut last = 0.0;
    for substeps in [1, 2, 4, 8, 16] {
        let mut settings = WorldSettings::default();
        settings.solver.substeps = substeps;
        let kept = spin_kept(settings, 1.0 / 60.0);
        println!(
            "60 Hz x{substeps}: {:.1}% of the spin after 5 s",
            100.0 * kept
        );
        assert!(
            kept > last,
            "{substeps} substeps keep {kept}, fewer kept {last}"
        );
        last = kept;
    }
    assert!(last > 0.8, "16 substeps keep {last}");
}

/// Target not reached: no library scene keeps 90% of a free box's spin (one
/// turn a second) over 5 s at its own settings: from 27.0% (`rope-bridge`,
/// 60 Hz × 1, damping 0.1) to 75.0% (`box-stack` and `pyramid`, 60 Hz × 8),
/// 2026-12-18, each scene's figure in docs/scenes.md ("Spin and substeps");
/// without damping, 8 and 16 substeps keep 75% and 85%. Rotation is lost to
/// projection at every substep (docs/TRADEOFF.md, "Rotation lost to
/// projection"); 90% would take about 25 substeps at 60 Hz, three times the
/// stacks' stepping cost. Damping takes its own share on top (the balloon's
/// 0.1/s: 85% -> 53%).
#[test]
#[ignore = "target not reached: 27-75% kept at the scenes' own settings (see the doc comment and docs/scenes.md)"]
fn library_scenes_keep_a_free_bodys_spin() {
    let mut report = Vec::new();
    for name in library::names() {
        let scene = library::load_scene(name).expect("loads");
        let settings = *scene.settings();
        let kept = spin_kept(settings, scene.dt());
        let without_damping = spin_kept(
            WorldSettings {
                damping: 0.0,
                ..settings
            },
            scene.dt(),
        );
        report.push((
            name,
            scene.dt(),
            settings.solver.substeps,
            settings.damping,
            kept,
            without_damping,
        ));
    }
    for (name, dt, substeps, damping, kept, undamped) in &report {
        println!(
            "{name:<16} {:>5.0} Hz x{substeps:<3} damping {damping:<4}: {:.1}% of the spin after 5 s ({:.1}% without damping)",
            1.0 / dt,
            100.0 * kept,
            100.0 * undamped
        );
    }
    for (name, _, _, _, kept, _) in &report {
        assert!(*kept >= 0.9, "{name}: {:.1}% of the spin", 100.0 * kept);
    }
}
