//! The 10-high pyramid of boxes (`scenes/pyramid.toml`) stands still.

use quiver_physics::DVec3;
use quiver_scene::library;

/// Runs the pyramid for 5 s; returns (kinetic energy at the end, worst
/// horizontal drift of a box centre, worst sink).
fn settle() -> (f64, f64, f64) {
    let scene = library::load_scene("pyramid").expect("loads");
    let mut world = scene.build().expect("builds");
    let boxes: Vec<_> = world.bodies().rigid_ids().collect();
    assert_eq!(boxes.len(), 55, "a 10-high pyramid has 55 boxes");
    let start: Vec<DVec3> = boxes
        .iter()
        .map(|&b| world.body_pose(b).expect("rigid").position)
        .collect();
    let mut worst_drift = 0.0f64;
    for _ in 0..300 {
        world.step();
        for (k, &b) in boxes.iter().enumerate() {
            let p = world.body_pose(b).expect("rigid").position;
            let drift = ((p - start[k]) * DVec3::new(1.0, 0.0, 1.0)).length();
            worst_drift = worst_drift.max(drift);
        }
    }
    let kinetic = world.energy().kinetic;
    let sink = boxes
        .iter()
        .zip(&start)
        .map(|(&b, s)| s.y - world.body_pose(b).expect("rigid").position.y)
        .fold(0.0f64, f64::max);
    println!(
        "pyramid after 5 s: kinetic {kinetic:.3e} J, worst drift {worst_drift:.4} m, worst sink {sink:.4} m"
    );
    (kinetic, worst_drift, sink)
}

/// A collapse guard, not the target: the pyramid stands (no box 5 cm out of
/// place, none sunk 1 cm into another).
#[test]
fn pyramid_does_not_collapse_in_five_seconds() {
    let (_, worst_drift, sink) = settle();
    assert!(
        worst_drift < 0.05,
        "a box moved {worst_drift} m horizontally"
    );
    assert!(sink < 0.01, "a box sank {sink} m");
}

/// The scene's 8 × 5 with stack mass scaling keeps every box within 5 mm
/// over 5 s (measured 0.9 mm).
#[test]
fn pyramid_boxes_stay_within_a_few_millimetres_for_five_seconds() {
    let (_, worst_drift, _) = settle();
    assert!(
        worst_drift < 0.005,
        "a box moved {worst_drift} m horizontally"
    );
}

/// With the scene's stack mass scaling the boxes rest and fall asleep
/// (measured 0 J after 5 s; 6.6e-6 J with sleeping off): without it a few
/// Gauss-Seidel iterations do not carry ten rows of weight to the ground.
#[test]
fn pyramid_comes_to_rest_within_five_seconds() {
    let (kinetic, _, _) = settle();
    assert!(kinetic < 1.0e-3, "kinetic energy {kinetic} J after 5 s");
}

/// The pyramid stands a minute as shipped, sleeping on: its top box stays
/// within 1 cm (measured 0.018 mm; with sleeping off, 0.020 mm after 60 s,
/// `box_contacts -- pyramid --no-sleep`).
#[test]
fn pyramid_stands_for_a_minute() {
    let scene = library::load_scene("pyramid").expect("loads");
    let mut world = scene.build().expect("builds");
    let top = world.bodies().rigid_ids().last().expect("boxes");
    let start = world.body_pose(top).expect("rigid").position;
    let mut drift = 0.0f64;
    for _ in 0..3600 {
        world.step();
        drift = drift.max((world.body_pose(top).expect("rigid").position - start).length());
    }
    println!("pyramid over 60 s: top box drift {drift:.4} m");
    assert!(drift < 0.01, "the top box drifted {drift} m");
}
