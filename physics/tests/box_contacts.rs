//! Rigid boxes against rigid boxes at every orientation: the deepest overlap
//! over a run, by a separating-axis check on the recovered poses
//! ([`quiver_physics::bodies::box_overlap`]), stays under 1% of the box.

use glam::DQuat;
use quiver_physics::bodies::{BodyId, box_overlap};
use quiver_physics::{DVec3, Material, ParticleId, Shape, SolverSettings, World, WorldSettings};

fn world(iterations: u32, substeps: u32) -> World {
    quiver_physics::builders::grounded_world(substeps, iterations, 1.0 / 60.0)
        .expect("valid settings")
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

/// Ten 0.5 m boxes on the ground, box `k` turned `k × yaw_step` degrees
/// about the vertical and of mass `mass(k)`; returns the top one.
fn stack_of_ten(w: &mut World, yaw_step: f64, mass: impl Fn(usize) -> f64) -> BodyId {
    let mut top = None;
    for k in 0..10 {
        let yaw = DQuat::from_rotation_y((yaw_step * k as f64).to_radians());
        let centre = DVec3::new(0.0, 0.25 + 0.5 * k as f64, 0.0);
        top = Some(
            w.add_box(
                centre,
                DVec3::splat(0.25),
                yaw,
                mass(k),
                Material::default(),
            )
            .expect("box"),
        );
    }
    top.expect("ten boxes")
}

/// The farthest `body` gets from where it starts over `steps`.
fn top_drift(w: &mut World, body: BodyId, steps: usize) -> f64 {
    let start = w.body_pose(body).expect("rigid").position;
    let mut drift = 0.0f64;
    for _ in 0..steps {
        w.step();
        drift = drift.max((w.body_pose(body).expect("rigid").position - start).length());
    }
    drift
}

#[test]
fn stack_of_ten_each_turned_ten_degrees_stands_for_thirty_seconds() {
    // The box-stack scene's 8 substeps × 5 iterations.
    let mut w = world(5, 8);
    let top = stack_of_ten(&mut w, 10.0, |_| 1.0);
    let drift = top_drift(&mut w, top, 1800);
    println!("twisted stack: top box drift {drift:.5} m over 30 s");
    assert!(drift < 0.02, "the top box drifted {drift} m");
}

#[test]
fn two_hundred_boxes_poured_into_a_box_rest_apart() {
    use quiver_physics::builders::{BoxPileDesc, box_pile};
    let mut w = World::new(
        WorldSettings {
            solver: SolverSettings {
                iterations: 4,
                substeps: 4,
                ..SolverSettings::default()
            },
            ..WorldSettings::default()
        },
        1.0 / 60.0,
    )
    .expect("world");
    let (size, half_width) = (0.2, 1.0);
    let desc = BoxPileDesc {
        count: 200,
        size,
        mass: 0.5,
        half_width,
        wall_height: 4.0,
        seed: 7,
        material: Material::default(),
    };
    let boxes = box_pile(&mut w, &desc, None).expect("pile");
    for _ in 0..600 {
        w.step();
    }
    let half = DVec3::splat(size / 2.0);
    let poses: Vec<_> = boxes
        .iter()
        .map(|&b| w.body_pose(b).expect("rigid"))
        .collect();
    let mut deepest = 0.0f64;
    for i in 0..poses.len() {
        for j in i + 1..poses.len() {
            deepest = deepest.max(box_overlap(&poses[i], half, &poses[j], half));
        }
    }
    let escaped = poses
        .iter()
        .filter(|p| {
            let c = p.position;
            !c.is_finite() || c.x.abs() > half_width || c.z.abs() > half_width || c.y < 0.0
        })
        .count();
    let kinetic = w.energy().kinetic;
    println!(
        "box pile after 10 s: deepest overlap {deepest:.4} m, escaped {escaped}, kinetic {kinetic:.3e} J"
    );
    assert!(deepest < 0.02, "two boxes overlap by {deepest} m");
    assert_eq!(escaped, 0, "{escaped} boxes left the box");
    // 100 kg of boxes: 0.05 J is a mean speed of 3 cm/s.
    assert!(kinetic < 0.05, "kinetic energy {kinetic} J after 10 s");
}

/// A 0.2 m box thrown at 30 m/s (half a metre per step at 60 Hz) at a
/// 5 cm thick target, without gravity; returns how far past the target's
/// far face the box's centre got (negative: it never passed it) and the
/// deepest overlap.
fn throw_at(target_half: DVec3, target_mass: f64) -> (f64, f64) {
    let mut w = World::new(
        WorldSettings {
            gravity: DVec3::ZERO,
            ..WorldSettings::default()
        },
        1.0 / 60.0,
    )
    .expect("world");
    let half = DVec3::splat(0.1);
    let target = w
        .add_box(
            DVec3::ZERO,
            target_half,
            DQuat::IDENTITY,
            target_mass,
            Material::default(),
        )
        .expect("target");
    let thrown = w
        .add_box(
            DVec3::new(-2.0, 0.0, 0.0),
            half,
            DQuat::from_rotation_y(0.3),
            1.0,
            Material::default(),
        )
        .expect("box");
    let corners: Vec<u32> = w.bodies().get(thrown).expect("body").particles.clone();
    for p in corners {
        w.set_velocity(ParticleId(p), DVec3::new(30.0, 0.0, 0.0))
            .expect("velocity");
    }
    let (mut past, mut deepest) = (f64::NEG_INFINITY, 0.0f64);
    for _ in 0..60 {
        w.step();
        let (pt, pb) = (
            w.body_pose(target).expect("rigid"),
            w.body_pose(thrown).expect("rigid"),
        );
        past = past.max(pb.position.x - (pt.position.x + target_half.x));
        deepest = deepest.max(box_overlap(&pt, target_half, &pb, half));
    }
    (past, deepest)
}

#[test]
fn a_box_at_thirty_metres_a_second_does_not_pass_a_five_centimetre_plank() {
    // A free plank 5 cm thick, 1 m square, of 2 kg.
    let (past, deepest) = throw_at(DVec3::new(0.025, 0.5, 0.5), 2.0);
    println!(
        "30 m/s box vs 5 cm plank: centre {past:.4} m past the plank's far face, deepest overlap {deepest:.4} m"
    );
    assert!(past < -0.05, "the box's centre got {past} m past the plank");
    assert!(deepest < 0.01, "overlap {deepest} m");
}

#[test]
fn a_box_at_thirty_metres_a_second_does_not_pass_another_box() {
    let (past, deepest) = throw_at(DVec3::splat(0.1), 1.0);
    println!(
        "30 m/s box vs box: centre {past:.4} m past the other's far face, deepest overlap {deepest:.4} m"
    );
    assert!(
        past < 0.0,
        "the box's centre got {past} m past the other box"
    );
    assert!(deepest < 0.01, "overlap {deepest} m");
}

#[test]
fn boxes_made_inside_each_other_separate_along_the_shallowest_axis() {
    let mut w = World::new(
        WorldSettings {
            gravity: DVec3::ZERO,
            ..WorldSettings::default()
        },
        1.0 / 60.0,
    )
    .expect("world");
    // 1 m cubes 0.3 m apart in x, 0.1 m in y: 0.7 m of overlap along x,
    // 0.9 m along y, 1 m along z.
    let a = cube(&mut w, DVec3::ZERO, DQuat::IDENTITY);
    let b = cube(&mut w, DVec3::new(0.3, 0.1, 0.0), DQuat::IDENTITY);
    let half = DVec3::splat(0.5);
    let mut steps = None;
    for step in 1..=60 {
        w.step();
        let (pa, pb) = (
            w.body_pose(a).expect("rigid"),
            w.body_pose(b).expect("rigid"),
        );
        if steps.is_none() && box_overlap(&pa, half, &pb, half) < 1e-3 {
            steps = Some(step);
        }
    }
    let (pa, pb) = (
        w.body_pose(a).expect("rigid"),
        w.body_pose(b).expect("rigid"),
    );
    let apart = pb.position - pa.position;
    println!("deep overlap: apart within {steps:?} steps, centres now {apart:.4} apart");
    let steps = steps.expect("the boxes never separated");
    assert!(steps <= 10, "separated only after {steps} steps");
    assert!(apart.x >= 1.0 - 1e-3, "not apart along x: {apart}");
    assert!(
        apart.y.abs() < 0.2 && apart.z.abs() < 0.05,
        "pushed off-axis: {apart}"
    );
    assert!(
        box_overlap(&pa, half, &pb, half) < 1e-3,
        "overlapping again at the end"
    );
}

/// How far a box resting on a slope of `degrees` (μs 0.6, μk 0.48) moves in
/// its second second, at `iterations` per step.
fn slide_speed(iterations: u32, degrees: f64) -> f64 {
    let mut w = World::new(
        WorldSettings {
            solver: SolverSettings {
                iterations,
                ..SolverSettings::default()
            },
            ..WorldSettings::default()
        },
        1.0 / 60.0,
    )
    .expect("world");
    let material = Material {
        static_friction: 0.6,
        kinetic_friction: 0.48,
        restitution: 0.0,
    };
    let tilt = DQuat::from_rotation_z(degrees.to_radians());
    let normal = tilt * DVec3::Y;
    w.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal,
        },
        material,
    )
    .expect("slope");
    let b = w
        .add_box(normal * 0.25, DVec3::splat(0.25), tilt, 1.0, material)
        .expect("box");
    for _ in 0..60 {
        w.step();
    }
    let start = w.body_pose(b).expect("rigid").position;
    for _ in 0..60 {
        w.step();
    }
    (w.body_pose(b).expect("rigid").position - start).length()
}

#[test]
fn box_friction_holds_to_atan_mu_at_any_iteration_count() {
    // atan 0.6 = 31.0°: within 10% the box holds at 28° and slides at 34°.
    for iterations in [1, 2, 5, 10, 20] {
        let (held, slid) = (slide_speed(iterations, 28.0), slide_speed(iterations, 34.0));
        println!("{iterations:>2} iterations: {held:.4} m/s at 28°, {slid:.3} m/s at 34°");
        assert!(
            held < 0.1,
            "{iterations} iterations: slides at {held} m/s at 28°"
        );
        assert!(
            slid > 1.0,
            "{iterations} iterations: only {slid} m/s at 34°"
        );
    }
}

#[test]
fn heavy_on_light_stack_stands_for_a_minute() {
    // Ten boxes of 1 to 10 kg from the bottom up, the box-stack scene's 8 × 5
    // with the pyramid's stack mass scaling (without it: 8.8 mm, 0.08 J of
    // jitter).
    let mut w = world(5, 8);
    let mut collision = *w.collision_settings();
    collision.stack_mass_scaling = 2.0;
    w.set_collision_settings(collision).expect("scaling");
    let top = stack_of_ten(&mut w, 0.0, |k| (k + 1) as f64);
    let drift = top_drift(&mut w, top, 3600);
    println!("heavy on light: top box drift {drift:.5} m over 60 s");
    assert!(drift < 0.01, "the top box drifted {drift} m");
}

/// How deep a capsule (axis `a`–`b`, `radius`) reaches into a box of half
/// extents `half` at `pose`: the radius less the least distance from 200
/// points of the axis to the box (negative inside).
fn capsule_depth(
    pose: &quiver_physics::bodies::Pose,
    half: DVec3,
    a: DVec3,
    b: DVec3,
    radius: f64,
) -> f64 {
    let to_box = pose.orientation.inverse();
    (0..=200)
        .map(|k| {
            let p = to_box * (a.lerp(b, f64::from(k) / 200.0) - pose.position);
            let q = p.abs() - half;
            q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
        })
        .map(|distance| radius - distance)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn a_box_on_a_capsule_rests_on_it_at_every_yaw() {
    // A 0.2 m-radius log 3 m long, 0.2 m above the ground; a 1 m box dropped
    // on it from 1.2 m, turned about the vertical.
    let (a, b, radius) = (DVec3::new(-1.5, 0.4, 0.0), DVec3::new(1.5, 0.4, 0.0), 0.2);
    let half = DVec3::splat(0.5);
    // Level and centred, then tumbling (tilted about all axes) off centre.
    let drops = [0.0f64, 30.0, 45.0, 80.0]
        .map(|yaw| (yaw, DQuat::from_rotation_y(yaw.to_radians()), DVec3::ZERO))
        .into_iter()
        .chain([(
            -1.0,
            DQuat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.2),
            DVec3::new(0.9, 0.3, 0.2),
        )]);
    for (yaw, rotation, offset) in drops {
        let mut w = world(10, 1);
        w.add_collider(Shape::Capsule { a, b, radius }, Material::default())
            .expect("capsule");
        let body = cube(&mut w, DVec3::new(0.0, 1.2, 0.0) + offset, rotation);
        let mut deepest = 0.0f64;
        for _ in 0..240 {
            w.step();
            let pose = w.body_pose(body).expect("rigid");
            deepest = deepest.max(capsule_depth(&pose, half, a, b, radius));
        }
        let top = w.body_pose(body).expect("rigid").position;
        println!(
            "capsule, yaw {yaw:>3}° (-1: tumbling): deepest overlap {deepest:.5} m, box at {top}"
        );
        assert!(deepest < 0.01, "yaw {yaw}: overlap {deepest} m");
        // Resting across the log or tipped off it onto the ground, never in it.
        assert!(top.y > 0.45, "yaw {yaw}: box at {top}");
    }
}
