//! Property tests: random small worlds never produce NaN or infinity, and on a
//! chain each Gauss-Seidel iteration never raises the summed (L1) violation.

mod common;

use std::f64::consts::PI;

use proptest::prelude::*;
use quiver_physics::{
    ConstraintOrder, DVec3, ParticleDesc, ParticleId, SolverKind, SolverSettings, World,
    WorldSettings,
};

fn vec3(half: f64) -> impl Strategy<Value = DVec3> {
    (-half..half, -half..half, -half..half).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn mass() -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 4 => 1.0e-3..1.0e3f64]
}

/// A constraint of any kind on particles picked by `picks` (taken modulo the
/// particle count), with parameters from `params`.
#[derive(Clone, Debug)]
struct ConstraintSpec {
    kind: u8,
    picks: [usize; 6],
    params: [f64; 3],
}

fn constraint() -> impl Strategy<Value = ConstraintSpec> {
    (
        0u8..9,
        prop::array::uniform6(0usize..64),
        prop::array::uniform3(0.0..1.0f64),
    )
        .prop_map(|(kind, picks, params)| ConstraintSpec {
            kind,
            picks,
            params,
        })
}

/// Adds `spec`; a refusal (repeated particle, flat volume...) is fine here,
/// the API boundary has its own tests.
fn add(world: &mut World, spec: &ConstraintSpec) {
    let n = world.particle_count();
    let id = |k: usize| ParticleId((spec.picks[k] % n) as u32);
    let ids: Vec<ParticleId> = (0..6).map(id).collect();
    let [x, y, z] = spec.params;
    let length = Some(2.0 * x);
    let _ = match spec.kind {
        0 => world.add_distance(ids[0], ids[1], length).map(|_| ()),
        1 => world.add_min_distance(ids[0], ids[1], length).map(|_| ()),
        2 => world.add_max_distance(ids[0], ids[1], length).map(|_| ()),
        3 => world
            .add_pin(ids[0], Some(DVec3::new(x, y, z) * 4.0 - 2.0))
            .map(|_| ()),
        4 => world
            .add_plane(
                DVec3::new(0.0, -1.0, 0.0),
                DVec3::new(x - 0.5, 1.0, z - 0.5),
                None,
            )
            .map(|_| ()),
        5 => {
            let (lo, hi) = (x.min(y) * PI, x.max(y) * PI);
            world.add_angle(ids[0], ids[1], ids[2], lo, hi).map(|_| ())
        }
        6 => world
            .add_coplanar(&ids[..4 + (spec.picks[5] % 3)])
            .map(|_| ()),
        7 => world
            .add_collinear(&ids[..3 + (spec.picks[5] % 3)])
            .map(|_| ()),
        _ => world
            .add_volume(&ids[..4], &[], &[], Some(0.01 + 2.0 * z))
            .map(|_| ()),
    };
}

fn solver_settings() -> impl Strategy<Value = SolverSettings> {
    (1u32..20, 1u32..4, any::<bool>(), 0u8..3, 0.5..1.5f64).prop_map(
        |(iterations, substeps, jacobi, order, relaxation)| SolverSettings {
            iterations,
            substeps,
            solver: if jacobi {
                SolverKind::Jacobi
            } else {
                SolverKind::GaussSeidel
            },
            order: match order {
                0 => ConstraintOrder::Batched,
                1 => ConstraintOrder::Sequential,
                _ => ConstraintOrder::MostViolatedFirst,
            },
            relaxation,
            ..SolverSettings::default()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_worlds_never_produce_nan(
        particles in prop::collection::vec((vec3(2.0), mass(), vec3(5.0)), 3..8),
        constraints in prop::collection::vec(constraint(), 1..10),
        solver in solver_settings(),
        dt in 1.0e-5..0.5f64,
        damping in 0.0..1.0f64,
    ) {
        let settings = WorldSettings {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping,
            solver,
            ..WorldSettings::default()
        };
        let mut world = World::new(settings, dt).expect("valid settings");
        for (p, m, v) in &particles {
            world.add_particle(ParticleDesc::new(*p, *m).with_velocity(*v)).expect("valid particle");
        }
        for spec in &constraints {
            add(&mut world, spec);
        }
        for _ in 0..10 {
            let report = world.step();
            prop_assert!(report.max_violation.is_finite(), "{report:?}");
            for p in world.particles().positions() {
                prop_assert!(p.is_finite(), "position {p:?}");
            }
            for v in world.velocities() {
                prop_assert!(v.is_finite(), "velocity {v:?}");
            }
        }
        prop_assert!(world.max_violation().is_finite());
    }
}

/// `Σ_i | |p_i - p_{i+1}| - L_i |`.
fn l1_violation(p: &[DVec3], lengths: &[f64]) -> f64 {
    p.windows(2)
        .zip(lengths)
        .map(|(w, l)| ((w[0] - w[1]).length() - l).abs())
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Each projection zeroes its own |C_i| and moves its two particles by at
    /// most |C_i| in total, so its neighbours' |C| grow by at most |C_i|: the
    /// L1 violation of a chain never rises within a Gauss-Seidel iteration.
    #[test]
    fn chain_l1_violation_never_rises(
        links in prop::collection::vec((vec3(2.0), 1.0e-2..1.0e2f64, 0.05..2.0f64), 2..10),
        last in vec3(2.0),
        pinned in any::<bool>(),
    ) {
        let mut world = common::still_world(1.0 / 60.0);
        let mut ids = Vec::new();
        for (k, (p, m, _)) in links.iter().enumerate() {
            let m = if pinned && k == 0 { 0.0 } else { *m };
            ids.push(world.add_particle(ParticleDesc::new(*p, m)).expect("valid particle"));
        }
        ids.push(world.add_particle(ParticleDesc::new(last, 1.0)).expect("valid particle"));
        let lengths: Vec<f64> = links.iter().map(|l| l.2).collect();
        for (pair, l) in ids.windows(2).zip(&lengths) {
            world.add_distance(pair[0], pair[1], Some(*l)).expect("distinct particles");
        }
        // Rounding slack: 1e-12 relative to the chain's own size.
        let scale: f64 = lengths.iter().sum::<f64>()
            + common::positions(&world).windows(2).map(|w| (w[0] - w[1]).length()).sum::<f64>();
        let mut before = l1_violation(&common::positions(&world), &lengths);
        for iteration in 0..30 {
            world.relax(1);
            let after = l1_violation(&common::positions(&world), &lengths);
            prop_assert!(
                after <= before + 1.0e-12 * scale,
                "iteration {iteration}: L1 violation rose from {before} to {after}"
            );
            before = after;
        }
    }
}
