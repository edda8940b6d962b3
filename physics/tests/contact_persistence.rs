//! Contacts kept from substep to substep by their features: resting stacks
//! hold still with them and creep without. Each scene runs twice, persistence
//! on and off, and reports per-step jitter (the largest displacement of any
//! box vertex in one step, RMS over 5 s after 2 s of settling), the share of
//! contacts whose features were not in contact the step before (churn) and
//! the share that kept their points from the substep before.

use glam::DQuat;
use quiver_physics::{DVec3, Material, SleepSettings, World, builders};

const SETTLE_STEPS: usize = 120;
const MEASURE_STEPS: usize = 300;

/// What one run measured.
#[derive(Debug)]
struct Rest {
    /// RMS over the measured steps of the largest per-step vertex displacement (m).
    jitter: f64,
    /// Mean share of contacts per step with features new since the step before.
    churn: f64,
    /// Mean share of contacts per step that kept their points.
    kept: f64,
}

fn world(persist: bool, stack_mass_scaling: f64) -> World {
    let mut w = builders::grounded_world(8, 5, 1.0 / 60.0).expect("valid settings");
    // Awake throughout: a sleeping stack does not move at all.
    w.set_sleep_settings(SleepSettings::off())
        .expect("valid settings");
    let mut collision = *w.collision_settings();
    collision.persistent_contacts = persist;
    collision.stack_mass_scaling = stack_mass_scaling;
    w.set_collision_settings(collision).expect("collision");
    w
}

/// Ten 0.5 m boxes, one on another, as `tests/bodies.rs` stacks them.
fn stack(persist: bool) -> World {
    let mut w = world(persist, 0.0);
    for k in 0..10 {
        w.add_box(
            DVec3::new(0.0, 0.25 + 0.5 * k as f64, 0.0),
            DVec3::splat(0.25),
            DQuat::IDENTITY,
            1.0,
            Material::default(),
        )
        .expect("box");
    }
    w
}

/// The library's `pyramid`: 55 boxes, 10 high, 2.5 cm apart in a row.
fn pyramid(persist: bool) -> World {
    let mut w = world(persist, 2.0);
    builders::pyramid(
        &mut w,
        &builders::PyramidDesc::new(DVec3::ZERO, 10, 0.5, 0.025),
        None,
    )
    .expect("pyramid");
    w
}

fn measure(mut w: World) -> Rest {
    for _ in 0..SETTLE_STEPS {
        w.step();
    }
    let mut before: Vec<DVec3> = w.particles().positions().to_vec();
    let features = |w: &World| {
        let mut ids: Vec<_> = w
            .constraints()
            .body_contact
            .as_ref()
            .map(|set| set.contacts().iter().map(|c| c.feature).collect())
            .unwrap_or_default();
        ids.sort_unstable();
        ids
    };
    let mut last = features(&w);
    let (mut squares, mut churn, mut kept) = (0.0, 0.0, 0.0);
    for _ in 0..MEASURE_STEPS {
        w.step();
        let now = w.particles().positions();
        let largest = now
            .iter()
            .zip(&before)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        squares += largest * largest;
        before.copy_from_slice(now);
        let ids = features(&w);
        let set = w.constraints().body_contact.as_ref().expect("contacts");
        let count = ids.len().max(1) as f64;
        let new = ids
            .iter()
            .filter(|f| last.binary_search(f).is_err())
            .count();
        churn += new as f64 / count;
        kept += set.kept() as f64 / count;
        last = ids;
    }
    let steps = MEASURE_STEPS as f64;
    Rest {
        jitter: (squares / steps).sqrt(),
        churn: churn / steps,
        kept: kept / steps,
    }
}

fn compare(name: &str, build: fn(bool) -> World) -> (Rest, Rest) {
    let (with, without) = (measure(build(true)), measure(build(false)));
    println!(
        "{name}: jitter RMS {:.3e} m with feature ids, {:.3e} m without ({:.2}×); \
         churn {:.4} / {:.4}; kept {:.3} / {:.3}",
        with.jitter,
        without.jitter,
        without.jitter / with.jitter,
        with.churn,
        without.churn,
        with.kept,
        without.kept,
    );
    (with, without)
}

#[test]
fn a_resting_stack_of_ten_keeps_its_contacts() {
    // Without stack mass scaling (the box-stack scene) the ten boxes rock by
    // some 40 µm a step whether or not contacts are kept: the normal solve's
    // residue, which kept points do not change. The test holds that the
    // points are kept and the rocking is no worse for it.
    let (with, without) = compare("stack of ten", stack);
    assert!(with.kept > 0.9, "only {:.3} of contacts kept", with.kept);
    assert_eq!(without.kept, 0.0);
    assert!(
        with.jitter < 1.1 * without.jitter,
        "jitter {} m with ids, {} m without",
        with.jitter,
        without.jitter
    );
}

#[test]
fn the_pyramid_keeps_its_contacts_and_stops_creeping() {
    // Measured: 5e-15 m a step with feature ids, 4.6e-6 m without.
    let (with, without) = compare("pyramid", pyramid);
    assert!(with.kept > 0.8, "only {:.3} of contacts kept", with.kept);
    assert_eq!(without.kept, 0.0);
    assert!(
        with.jitter < 0.01 * without.jitter,
        "jitter {} m with ids, {} m without",
        with.jitter,
        without.jitter
    );
}
