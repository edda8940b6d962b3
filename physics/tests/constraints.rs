//! Every constraint kind, alone: satisfied after one projection, a satisfied
//! inequality moves nothing, and an immovable (mass 0) particle never moves.
//! The optimality of each projection is in `minimal_displacement.rs`.

mod common;

use std::f64::consts::PI;

use common::{TestResult, add_all, bits, earth_world, positions, still_world};
use quiver_physics::{DVec3, ParticleDesc, ParticleId, World};

const DT: f64 = 1.0 / 60.0;

/// One violated configuration per kind, with the given masses (the number of
/// masses is the number of particles the kind uses).
#[derive(Clone, Copy, Debug)]
enum Kind {
    Distance,
    MinDistance,
    MaxDistance,
    Pin,
    Plane,
    Angle,
    Coplanar,
    Collinear,
    Volume,
}

const ALL: [Kind; 9] = [
    Kind::Distance,
    Kind::MinDistance,
    Kind::MaxDistance,
    Kind::Pin,
    Kind::Plane,
    Kind::Angle,
    Kind::Coplanar,
    Kind::Collinear,
    Kind::Volume,
];

impl Kind {
    fn particle_count(self) -> usize {
        match self {
            Kind::Pin | Kind::Plane => 1,
            Kind::Distance | Kind::MinDistance | Kind::MaxDistance => 2,
            Kind::Angle => 3,
            Kind::Volume => 4,
            Kind::Collinear => 5,
            Kind::Coplanar => 6,
        }
    }

    /// Tolerance on the violation left after one projection (m).
    fn tolerance(self) -> f64 {
        match self {
            Kind::Angle | Kind::Volume => 1.0e-9,
            _ => 1.0e-12,
        }
    }
}

fn violated_positions(kind: Kind) -> Vec<DVec3> {
    match kind {
        Kind::Distance | Kind::MaxDistance => {
            vec![DVec3::new(0.1, 0.2, -0.3), DVec3::new(1.9, 0.7, 0.4)]
        }
        Kind::MinDistance => vec![DVec3::new(0.1, 0.2, -0.3), DVec3::new(0.4, 0.1, -0.1)],
        Kind::Pin => vec![DVec3::new(0.5, -1.0, 2.0)],
        Kind::Plane => vec![DVec3::new(0.3, -0.4, 0.2)],
        // 160 degrees at b, limited to [20, 100] degrees.
        Kind::Angle => {
            let theta = 160.0f64.to_radians();
            vec![
                DVec3::new(1.2, 0.0, 0.0),
                DVec3::ZERO,
                DVec3::new(0.8 * theta.cos(), 0.8 * theta.sin(), 0.1),
            ]
        }
        Kind::Coplanar => vec![
            DVec3::new(0.0, 0.1, 0.0),
            DVec3::new(1.0, -0.2, 0.1),
            DVec3::new(0.9, 0.3, 1.2),
            DVec3::new(-0.1, 0.0, 0.8),
            DVec3::new(0.5, 0.4, 0.5),
            DVec3::new(0.2, -0.3, 0.3),
        ],
        Kind::Collinear => vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.2, -0.1),
            DVec3::new(2.0, -0.3, 0.2),
            DVec3::new(3.1, 0.1, 0.3),
            DVec3::new(3.9, 0.4, -0.2),
        ],
        Kind::Volume => vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.1, 0.0),
            DVec3::new(0.2, 1.1, 0.1),
            DVec3::new(0.1, 0.2, 0.9),
        ],
    }
}

/// Builds a still world holding one violated constraint of `kind`.
fn lone(
    kind: Kind,
    masses: &[f64],
) -> Result<(World, Vec<ParticleId>), Box<dyn std::error::Error>> {
    let mut world = still_world(DT);
    let p = violated_positions(kind);
    assert_eq!(p.len(), masses.len(), "{kind:?} uses {} particles", p.len());
    let ids = add_all(&mut world, &p, masses);
    add_constraint(&mut world, kind, &ids)?;
    Ok((world, ids))
}

fn add_constraint(world: &mut World, kind: Kind, ids: &[ParticleId]) -> TestResult {
    match kind {
        Kind::Distance => {
            world.add_distance(ids[0], ids[1], Some(1.0))?;
        }
        Kind::MinDistance => {
            world.add_min_distance(ids[0], ids[1], Some(1.0))?;
        }
        Kind::MaxDistance => {
            world.add_max_distance(ids[0], ids[1], Some(1.0))?;
        }
        Kind::Pin => {
            world.add_pin(ids[0], Some(DVec3::new(1.0, 2.0, 3.0)))?;
        }
        Kind::Plane => {
            world.add_plane(
                DVec3::new(0.0, 0.5, 0.0),
                DVec3::new(0.3, 1.0, -0.2),
                Some(ids),
            )?;
        }
        Kind::Angle => {
            world.add_angle(
                ids[0],
                ids[1],
                ids[2],
                20f64.to_radians(),
                100f64.to_radians(),
            )?;
        }
        Kind::Coplanar => {
            world.add_coplanar(ids)?;
        }
        Kind::Collinear => {
            world.add_collinear(ids)?;
        }
        Kind::Volume => {
            world.add_volume(ids, &[], &[], Some(0.5))?;
        }
    }
    Ok(())
}

fn unequal_masses(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.7 + 1.9 * i as f64).collect()
}

#[test]
fn every_kind_is_violated_before_and_satisfied_after_one_projection() -> TestResult {
    for kind in ALL {
        let (mut world, _) = lone(kind, &unequal_masses(kind.particle_count()))?;
        let before = world.max_violation();
        assert!(before > 0.05, "{kind:?} starts violated, got {before}");
        world.relax(1);
        let after = world.max_violation();
        assert!(
            after < kind.tolerance(),
            "{kind:?}: violation {after} after one projection (was {before})"
        );
    }
    Ok(())
}

#[test]
fn every_kind_is_satisfied_after_one_projection_with_equal_masses() -> TestResult {
    for kind in ALL {
        let (mut world, _) = lone(kind, &vec![1.0; kind.particle_count()])?;
        world.relax(1);
        let after = world.max_violation();
        assert!(after < kind.tolerance(), "{kind:?}: violation {after}");
    }
    Ok(())
}

/// Worlds whose one inequality already holds (strictly, or exactly on the bound).
fn satisfied_inequalities() -> Result<Vec<(&'static str, World)>, Box<dyn std::error::Error>> {
    let a = DVec3::new(0.1, -0.2, 0.3);
    let masses = [1.0, 3.0, 0.5];
    let mut out = Vec::new();

    let mut w = still_world(DT);
    let ids = add_all(&mut w, &[a, a + DVec3::new(1.3, 0.4, 0.0)], &masses[..2]);
    w.add_min_distance(ids[0], ids[1], Some(1.0))?;
    out.push(("min_distance, farther", w));

    let mut w = still_world(DT);
    let ids = add_all(&mut w, &[a, a + DVec3::new(0.3, 0.4, 0.1)], &masses[..2]);
    w.add_max_distance(ids[0], ids[1], Some(1.0))?;
    out.push(("max_distance, closer", w));

    for (name, max) in [
        ("min_distance, on bound", false),
        ("max_distance, on bound", true),
    ] {
        let mut w = still_world(DT);
        let ids = add_all(&mut w, &[a, a + DVec3::new(0.7, -0.1, 0.2)], &masses[..2]);
        if max {
            w.add_max_distance(ids[0], ids[1], None)?;
        } else {
            w.add_min_distance(ids[0], ids[1], None)?;
        }
        out.push((name, w));
    }

    let mut w = still_world(DT);
    let ids = add_all(&mut w, &[DVec3::new(0.2, 3.0, -1.0)], &masses[..1]);
    w.add_plane(DVec3::ZERO, DVec3::new(0.1, 1.0, 0.2), Some(&ids))?;
    w.add_ground()?;
    out.push(("plane, above", w));

    let mut w = still_world(DT);
    let ids = add_all(
        &mut w,
        &[DVec3::X, DVec3::ZERO, DVec3::new(0.0, 0.9, 0.1)],
        &masses,
    );
    w.add_angle(ids[0], ids[1], ids[2], PI / 6.0, 2.0 * PI / 3.0)?;
    out.push(("angle, within range", w));
    Ok(out)
}

#[test]
fn a_satisfied_inequality_moves_nothing() -> TestResult {
    for (name, mut world) in satisfied_inequalities()? {
        let before = bits(&positions(&world));
        assert_eq!(world.max_violation(), 0.0, "{name}");
        world.relax(5);
        assert_eq!(bits(&positions(&world)), before, "{name} moved a particle");
    }
    Ok(())
}

#[test]
fn an_immovable_particle_never_moves_under_any_kind() -> TestResult {
    for kind in ALL {
        for fixed in 0..kind.particle_count() {
            let mut masses = unequal_masses(kind.particle_count());
            masses[fixed] = 0.0;
            let (mut world, ids) = lone(kind, &masses)?;
            let before = world.position(ids[fixed])?;
            world.relax(10);
            assert_eq!(
                world.position(ids[fixed])?.to_array().map(f64::to_bits),
                before.to_array().map(f64::to_bits),
                "{kind:?}: immovable particle {fixed} moved"
            );
            for _ in 0..10 {
                world.step();
            }
            assert_eq!(world.position(ids[fixed])?, before, "{kind:?} after steps");
        }
    }
    Ok(())
}

#[test]
fn an_immovable_particle_ignores_gravity_velocity_and_impulses() -> TestResult {
    let mut world = earth_world(DT);
    let start = DVec3::new(1.0, 2.0, 3.0);
    let id = world.add_particle(ParticleDesc::new(start, 0.0).with_velocity(DVec3::X))?;
    world.apply_impulse(id, DVec3::new(0.0, 5.0, 0.0))?;
    world.set_velocity(id, DVec3::new(3.0, 0.0, 0.0))?;
    world.apply_force(id, DVec3::new(0.0, 0.0, 100.0))?;
    for _ in 0..100 {
        world.step();
    }
    assert_eq!(world.position(id)?, start);
    assert_eq!(world.velocity(id)?, DVec3::ZERO);
    Ok(())
}

#[test]
fn two_immovable_particles_make_an_equality_do_nothing() -> TestResult {
    let mut world = still_world(DT);
    let ids = add_all(&mut world, &violated_positions(Kind::Distance), &[0.0, 0.0]);
    world.add_distance(ids[0], ids[1], Some(1.0))?;
    let before = bits(&positions(&world));
    world.relax(3);
    assert_eq!(bits(&positions(&world)), before);
    assert!(world.max_violation() > 0.5, "the rod stays violated");
    Ok(())
}

/// The volume of the world's constraint `index`.
fn volume_of(world: &World, index: usize) -> f64 {
    let volumes = world.constraints().volume.as_ref().expect("a volume");
    volumes.volume(index, world.particles())
}

/// A flat (zero-volume) set has no scale that restores it, but its volume
/// gradient still points out of the plane: a flat tetrahedron and an
/// octahedron squashed flat (its two apexes in one point) inflate to their
/// rest volume in one step, and keep their momentum doing it.
#[test]
fn a_degenerate_volume_inflates() -> TestResult {
    let mut world = still_world(DT);
    let flat_tet = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)];
    let tet = add_all(&mut world, &flat_tet, &[1.0, 2.0, 1.0, 0.5]);
    world.add_volume(&tet, &[], &[], Some(0.1))?;
    // ±X, ±Y, +Z, -Z with both Z apexes at the centre.
    let squashed = [
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::ZERO,
        DVec3::ZERO,
    ];
    let octa = add_all(&mut world, &squashed, &[1.0, 1.0, 2.0, 2.0, 1.0, 3.0]);
    let [px, nx, py, ny, pz, nz] = [0, 1, 2, 3, 4, 5].map(|k| octa[k]);
    let faces = [
        [px, py, pz],
        [py, nx, pz],
        [nx, ny, pz],
        [ny, px, pz],
        [py, px, nz],
        [nx, py, nz],
        [ny, nx, nz],
        [px, ny, nz],
    ];
    let rest = 4.0 / 3.0;
    world.add_volume(&octa, &faces, &[], Some(rest))?;
    assert_eq!(volume_of(&world, 0), 0.0);
    assert_eq!(volume_of(&world, 1), 0.0);
    world.step();
    let (tet_volume, octa_volume) = (volume_of(&world, 0), volume_of(&world, 1));
    assert!(
        (tet_volume - 0.1).abs() < 1.0e-9,
        "tetrahedron {tet_volume}"
    );
    assert!(
        (octa_volume - rest).abs() < 1.0e-9 * rest,
        "octahedron {octa_volume}"
    );
    let masses = [1.0, 1.0, 2.0, 2.0, 1.0, 3.0];
    let centre: DVec3 = octa
        .iter()
        .zip(masses)
        .map(|(&id, m)| world.position(id).map(|p| p * m))
        .sum::<Result<DVec3, _>>()?;
    assert!(centre.length() < 1.0e-12, "centre of mass moved {centre:?}");
    Ok(())
}
