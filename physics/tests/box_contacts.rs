//! Rigid boxes against rigid boxes at every orientation: the deepest overlap
//! over a run, by a separating-axis check on the recovered poses
//! ([`quiver_physics::bodies::box_overlap`]), stays under 1% of the box.

use glam::DQuat;
use quiver_physics::bodies::{BodyId, box_overlap};
use quiver_physics::{DVec3, Material, Shape, SolverSettings, World, WorldSettings};

fn world(iterations: u32, substeps: u32) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations,
            substeps,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut w = World::new(settings, 1.0 / 60.0).expect("valid settings");
    w.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal: DVec3::Y,
        },
        Material::default(),
    )
    .expect("ground");
    w
}

fn cube(w: &mut World, centre: DVec3, rotation: DQuat) -> BodyId {
    w.add_box(
        centre,
        DVec3::splat(0.5),
        rotation,
        1.0,
        Material::default(),
    )
    .expect("box")
}

/// Runs `steps`; returns the deepest overlap of the two boxes over the run
/// and the upper box's final centre.
fn drop_on(lower: (DQuat, f64), upper: (DQuat, f64), offset: DVec3, steps: usize) -> (f64, DVec3) {
    let mut w = world(10, 1);
    let a = cube(&mut w, DVec3::new(0.0, lower.1, 0.0), lower.0);
    let b = cube(&mut w, DVec3::new(0.0, upper.1, 0.0) + offset, upper.0);
    let half = DVec3::splat(0.5);
    let mut deepest = 0.0f64;
    for _ in 0..steps {
        w.step();
        let (pa, pb) = (
            w.body_pose(a).expect("rigid"),
            w.body_pose(b).expect("rigid"),
        );
        deepest = deepest.max(box_overlap(&pa, half, &pb, half));
    }
    (deepest, w.body_pose(b).expect("rigid").position)
}

#[test]
fn box_on_a_turned_box_rests_on_top_at_every_yaw() {
    for degrees in [0.0f64, 15.0, 30.0, 45.0, 60.0, 89.0] {
        let yaw = DQuat::from_rotation_y(degrees.to_radians());
        let (deepest, top) = drop_on((yaw, 0.5), (DQuat::IDENTITY, 1.6), DVec3::ZERO, 240);
        println!(
            "yaw {degrees:>4}°: deepest overlap {:.5} m, upper box at y {:.4} m",
            deepest, top.y
        );
        assert!(deepest < 0.01, "yaw {degrees}°: overlap {deepest} m");
        assert!(
            (top.y - 1.5).abs() < 0.01,
            "yaw {degrees}°: upper box at {top}"
        );
    }
}

#[test]
fn crossed_edges_do_not_pass_through() {
    // The lower box edge-up (45° about x, on its lower edge), the upper
    // edge-down across it (45° about z), dropped from 10 cm above it.
    let lower = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_4);
    let upper = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
    let half_diagonal = 0.5 * 2f64.sqrt();
    let (deepest, top) = drop_on(
        (lower, half_diagonal),
        (upper, 3.0 * half_diagonal + 0.1),
        DVec3::ZERO,
        240,
    );
    println!("crossed edges: deepest overlap {deepest:.5} m, upper box at {top}");
    assert!(deepest < 0.01, "overlap {deepest} m");
}

#[test]
fn offset_box_stays_on_top() {
    let (deepest, top) = drop_on(
        (DQuat::IDENTITY, 0.5),
        (DQuat::IDENTITY, 1.6),
        DVec3::new(0.02, 0.0, 0.0),
        240,
    );
    println!("offset 2 cm: deepest overlap {deepest:.5} m, upper box at {top}");
    assert!(deepest < 0.01, "overlap {deepest} m");
    assert!((top.y - 1.5).abs() < 0.01, "upper box at {top}");
}
