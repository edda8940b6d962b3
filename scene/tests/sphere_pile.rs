//! 4,096 spheres settle in their open box (`scenes/sphere-pile.toml`).

use quiver_scene::library;

/// Runs the pile for 15 s (900 steps: it falls, stands in columns for a while,
/// collapses and comes to rest); returns the deepest overlap of two spheres
/// (m), having checked that every sphere is still in the box and the pile is
/// at rest.
fn settle() -> f64 {
    let scene = library::load_scene("sphere-pile").expect("loads");
    let solver = scene.settings().solver;
    assert_eq!((solver.substeps, solver.iterations), (8, 1));
    let mut world = scene.build().expect("builds");
    assert_eq!(world.particle_count(), 4096);
    let started = std::time::Instant::now();
    for _ in 0..900 {
        world.step();
    }
    let kinetic = world.energy().kinetic;
    // 409.6 kg of spheres: 0.5 J is an r.m.s. speed of 5 cm/s.
    assert!(kinetic < 0.5, "the pile is not at rest: {kinetic} J");
    let elapsed = started.elapsed();
    let radius = 0.05;
    let half_width = 1.0;
    let p = world.particles().positions();
    // All pairs through a sort on x: only neighbours within a diameter can overlap.
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].x.total_cmp(&p[b].x));
    let mut worst = 0.0f64;
    for (k, &a) in order.iter().enumerate() {
        for &b in &order[k + 1..] {
            if p[b].x - p[a].x >= 2.0 * radius {
                break;
            }
            worst = worst.max(2.0 * radius - p[a].distance(p[b]));
        }
        let q = p[a];
        assert!(q.y > radius * 0.95, "a sphere is in the floor: {q}");
        assert!(
            q.x.abs() <= half_width - radius * 0.95 && q.z.abs() <= half_width - radius * 0.95,
            "a sphere left the box: {q}"
        );
    }
    println!(
        "sphere pile: 900 steps in {elapsed:?}, deepest overlap {:.2}% of the radius",
        100.0 * worst / radius
    );
    worst
}

#[test]
fn four_thousand_spheres_settle_in_their_box_without_deep_penetration() {
    let radius = 0.05;
    let worst = settle();
    assert!(
        worst < 0.05 * radius,
        "deepest overlap {worst} m, more than 5% of the radius"
    );
}
