//! 4,096 spheres settle in their open box and sleep (`scenes/sphere-pile.toml`);
//! a ball dropped on the sleeping pile at 20 s wakes it without a pop, and it
//! sleeps again no deeper in itself than before.

use quiver_physics::{DVec3, ParticleDesc, World};
use quiver_scene::library;

const RADIUS: f64 = 0.05;
const HALF_WIDTH: f64 = 1.0;

/// The deepest overlap of two spheres (m), having checked that every sphere
/// is in the box. All pairs through a sort on x: only neighbours within a
/// diameter can overlap.
fn deepest_overlap(world: &World) -> f64 {
    let p = world.particles().positions();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].x.total_cmp(&p[b].x));
    let mut worst = 0.0f64;
    for (k, &a) in order.iter().enumerate() {
        for &b in &order[k + 1..] {
            if p[b].x - p[a].x >= 2.0 * RADIUS {
                break;
            }
            worst = worst.max(2.0 * RADIUS - p[a].distance(p[b]));
        }
        let q = p[a];
        assert!(q.y > RADIUS * 0.95, "a sphere is in the floor: {q}");
        assert!(
            q.x.abs() <= HALF_WIDTH - RADIUS * 0.95 && q.z.abs() <= HALF_WIDTH - RADIUS * 0.95,
            "a sphere left the box: {q}"
        );
    }
    worst
}

/// The pile as it ships, stepped until it all sleeps; returns the step.
fn asleep(world: &mut World) -> u64 {
    for step in 1..=120 {
        let report = world.step();
        if report.awake == 0 {
            return step;
        }
    }
    panic!("the pile is still awake at 2 s");
}

#[test]
fn four_thousand_spheres_come_to_rest_and_sleep_without_deep_penetration() {
    let scene = library::load_scene("sphere-pile").expect("loads");
    let solver = scene.settings().solver;
    assert_eq!((solver.substeps, solver.iterations), (2, 6));
    let mut world = scene.build().expect("builds");
    assert_eq!(world.particle_count(), 4096);
    let slept = asleep(&mut world);
    let worst = deepest_overlap(&world);
    println!(
        "sphere pile: asleep from step {slept}, deepest overlap {:.2}% of the radius",
        100.0 * worst / RADIUS
    );
    assert!(slept <= 60, "asleep only from step {slept}");
    assert!(
        worst < 0.02 * RADIUS,
        "deepest overlap {worst} m, more than 2% of the radius"
    );
    // Asleep, it is not stepped: 5 s later every bit is where it was.
    let before = world.particles().positions().to_vec();
    for _ in 0..300 {
        assert_eq!(world.step().iterations, 0);
    }
    assert_eq!(world.particles().positions(), &before[..]);
}

#[test]
fn a_ball_dropped_on_the_sleeping_pile_at_20_s_wakes_it_without_a_pop() {
    let scene = library::load_scene("sphere-pile").expect("loads");
    let mut world = scene.build().expect("builds");
    asleep(&mut world);
    while world.time() < 20.0 {
        world.step();
    }
    assert_eq!(world.asleep_count(), 4096, "still asleep at 20 s");
    let before_waking = deepest_overlap(&world);
    // A ball like the pile's, released 0.5 m above the top of a column near
    // the middle.
    let p = world.particles().positions().to_vec();
    let top = (0..p.len())
        .filter(|&i| p[i].x.abs() < 0.2 && p[i].z.abs() < 0.2)
        .max_by(|&a, &b| p[a].y.total_cmp(&p[b].y))
        .expect("a column in the middle");
    let drop = p[top] + DVec3::new(0.02, 2.0 * RADIUS + 0.5, 0.01);
    let ball = world
        .add_particle(ParticleDesc::new(drop, 0.1).with_radius(RADIUS))
        .expect("ball");
    // What gravity alone moves a particle from rest in one step of this
    // scene's substeps: g h² (1 + 2 + ... + n).
    let n = f64::from(world.settings().solver.substeps);
    let h = world.substep_dt();
    let gravity = 9.81 * h * h * n * (n + 1.0) / 2.0;
    let (mut woke, mut largest) = (None, 0.0f64);
    for step in 1..=240 {
        let from = world.particles().positions()[..4096].to_vec();
        let report = world.step();
        if woke.is_none() && report.asleep < 4096 {
            assert_eq!(report.asleep, 0, "the pile is one island: it wakes whole");
            woke = Some(step);
        }
        if woke.is_some() {
            let to = &world.particles().positions()[..4096];
            let moved = to.iter().zip(&from).map(|(a, b)| a.distance(*b));
            largest = largest.max(moved.fold(0.0, f64::max));
            if report.awake == 0 {
                break;
            }
        }
    }
    let woke = woke.expect("the ball woke the pile");
    assert!(
        world.is_asleep(ball).expect("known"),
        "asleep again by 24 s"
    );
    let after = deepest_overlap(&world);
    println!(
        "ball drop: pile woke at step {woke} after the drop, largest step of a pile sphere \
         {:.3} mm (gravity's alone {:.3} mm), deepest overlap {:.3} mm before, {:.3} mm after",
        largest * 1e3,
        gravity * 1e3,
        before_waking * 1e3,
        after * 1e3
    );
    assert!(
        largest < 1.0e-3 + gravity,
        "a woken sphere moved {largest} m in one step"
    );
    assert!(
        after <= before_waking,
        "deepest overlap {after} m after waking, {before_waking} m before"
    );
}
