//! Rigid bodies made of particles: stacks, slopes, tumbling, poses.

use glam::DQuat;
use quiver_physics::{DVec3, SolverSettings, World, WorldSettings};
use quiver_physics::{Material, Shape};

fn world(iterations: u32, substeps: u32) -> World {
    let settings = WorldSettings {
        damping: 0.0,
        solver: SolverSettings {
            iterations,
            substeps,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    World::new(settings, 1.0 / 60.0).expect("valid settings")
}

fn ground(w: &mut World, material: Material) {
    w.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal: DVec3::Y,
        },
        material,
    )
    .expect("ground");
}

#[test]
fn ten_box_stack_stands_for_twenty_seconds() {
    // Substeps beat iterations here (Macklin et al. 2019): 8 × 5 holds the stack
    // where 2 × 10 or 1 × 20 let it fall (see docs/TRADEOFF.md).
    let mut w = world(5, 8);
    ground(&mut w, Material::default());
    let half = DVec3::splat(0.25);
    let boxes: Vec<_> = (0..10)
        .map(|k| {
            w.add_box(
                DVec3::new(0.0, 0.25 + 0.5 * k as f64, 0.0),
                half,
                DQuat::IDENTITY,
                1.0,
                Material::default(),
            )
            .expect("box")
        })
        .collect();
    let start: Vec<DVec3> = boxes
        .iter()
        .map(|&b| w.body_pose(b).expect("rigid").position)
        .collect();
    let mut worst_drift = 0.0f64;
    let mut worst_sink = 0.0f64;
    for step in 0..1200 {
        w.step();
        if step % 10 == 0 {
            for (k, &b) in boxes.iter().enumerate() {
                let pose = w.body_pose(b).expect("rigid");
                let drift = (pose.position - start[k]) * DVec3::new(1.0, 0.0, 1.0);
                worst_drift = worst_drift.max(drift.length());
                if k > 0 {
                    let below = w.body_pose(boxes[k - 1]).expect("rigid");
                    let gap = pose.position.y - below.position.y - 0.5;
                    worst_sink = worst_sink.max(-gap);
                }
            }
        }
    }
    println!("drift {worst_drift} m, sink {worst_sink} m");
    assert!(
        worst_drift < 0.01,
        "a box drifted {worst_drift} m horizontally"
    );
    assert!(
        worst_sink < 0.005,
        "a box sank {worst_sink} m into the one below"
    );
}

fn friction(mu: f64) -> Material {
    Material {
        static_friction: mu,
        kinetic_friction: mu,
        restitution: 0.0,
    }
}

/// Slides a box resting on a slope of `degrees` with friction `mu`; returns how
/// far it moved along the slope in two seconds.
fn slide_on_slope(degrees: f64, mu: f64) -> f64 {
    let mut w = world(5, 4);
    let tilt = DQuat::from_rotation_z(degrees.to_radians());
    let normal = tilt * DVec3::Y;
    w.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal,
        },
        friction(mu),
    )
    .expect("slope");
    let half = 0.25;
    let b = w
        .add_box(normal * half, DVec3::splat(half), tilt, 1.0, friction(mu))
        .expect("box");
    let start = w.body_pose(b).expect("rigid").position;
    for _ in 0..120 {
        w.step();
    }
    (w.body_pose(b).expect("rigid").position - start).length()
}

#[test]
fn box_on_a_twenty_degree_slope_sticks_with_friction_and_slides_without() {
    let sticky = slide_on_slope(20.0, 0.6);
    let slippery = slide_on_slope(20.0, 0.1);
    println!("moved {sticky} m with μ 0.6, {slippery} m with μ 0.1");
    assert!(sticky < 0.01, "with μ = 0.6 the box moved {sticky} m");
    assert!(
        slippery > 0.5,
        "with μ = 0.1 the box moved only {slippery} m"
    );
}

#[test]
fn box_dropped_on_a_corner_ends_flat_on_a_face() {
    let mut w = world(5, 4);
    ground(&mut w, Material::default());
    // A corner straight down: rotate (1,1,1) onto -y... roughly, with a small tilt.
    let tilt = DQuat::from_rotation_arc(DVec3::new(1.0, 1.0, 1.0).normalize(), DVec3::NEG_Y)
        * DQuat::from_rotation_x(0.05);
    let half = 0.25;
    let b = w
        .add_box(
            DVec3::new(0.0, 1.5, 0.0),
            DVec3::splat(half),
            tilt,
            1.0,
            Material::default(),
        )
        .expect("box");
    for _ in 0..300 {
        w.step();
    }
    let pose = w.body_pose(b).expect("rigid");
    let up = pose.orientation.inverse() * DVec3::Y;
    let alignment = up.abs().max_element();
    println!("pose {pose:?}, alignment {alignment}");
    assert!(
        alignment > 0.999,
        "the box is not flat on a face: local up {up}"
    );
    assert!(
        (pose.position.y - half).abs() < 0.005,
        "the box rests at y = {}",
        pose.position.y
    );
}

#[test]
fn recovered_pose_rebuilds_the_body() {
    let mut w = world(5, 1);
    let b = w
        .add_box(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(0.1, 0.2, 0.3),
            DQuat::from_rotation_y(0.4),
            1.0,
            Material::default(),
        )
        .expect("box");
    let pose = w.body_pose(b).expect("rigid");
    assert!((pose.position - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
    assert!(pose.orientation.dot(DQuat::from_rotation_y(0.4)).abs() > 1.0 - 1e-12);
    let moved = quiver_physics::bodies::Pose {
        position: DVec3::new(-5.0, 1.0, 0.0),
        orientation: DQuat::from_rotation_x(1.0),
    };
    w.set_body_pose(b, moved).expect("pose");
    w.set_gravity(DVec3::ZERO).expect("gravity");
    w.step();
    let again = w.body_pose(b).expect("rigid");
    assert!(
        (again.position - moved.position).length() < 1e-9,
        "{again:?}"
    );
    assert!(
        again.orientation.dot(moved.orientation).abs() > 1.0 - 1e-9,
        "{again:?}"
    );
}
