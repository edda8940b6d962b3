//! Heavy on light: a ball 10⁴ times heavier resting on another (stack mass
//! scaling), and a weight 10³ and 10⁶ times a link's mass hanging from a
//! ten-link chain (long-range attachments), at 60 Hz and at most 20
//! iterations.

use quiver_physics::builders::{self, Link, RopeDesc};
use quiver_physics::{DVec3, ParticleDesc, SolverSettings, World, WorldSettings};

fn world(iterations: u32) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    World::new(settings, 1.0 / 60.0).expect("valid settings")
}

#[test]
fn a_ball_ten_thousand_times_heavier_rests_on_another() {
    let radius = 0.1;
    let mut w = world(10);
    // Stack mass scaling makes the lower ball count exp(k · 2r) times heavier
    // than the upper one in their contact: here 100 times the mass ratio, so
    // the heavy ball is the one the contact moves (without it, 0.19 m of
    // overlap and the light ball thrown 7.5 m up; with k = 30, 1.2 cm).
    let mut collision = *w.collision_settings();
    collision.stack_mass_scaling = (100.0f64 * 1.0e4).ln() / (2.0 * radius);
    w.set_collision_settings(collision).expect("scaling");
    w.add_ground().expect("ground");
    let light = w
        .add_particle(ParticleDesc::new(DVec3::new(0.0, radius, 0.0), 1.0).with_radius(radius))
        .expect("light ball");
    let heavy = w
        .add_particle(
            ParticleDesc::new(DVec3::new(0.0, 3.0 * radius, 0.0), 1.0e4).with_radius(radius),
        )
        .expect("heavy ball");
    let (mut deepest, mut highest) = (0.0f64, 0.0f64);
    for _ in 0..300 {
        w.step();
        let (a, b) = (
            w.position(light).expect("light"),
            w.position(heavy).expect("heavy"),
        );
        deepest = deepest.max(2.0 * radius - (a - b).length());
        deepest = deepest.max(radius - a.y);
        highest = highest.max(a.y);
    }
    let (a, b) = (
        w.position(light).expect("light"),
        w.position(heavy).expect("heavy"),
    );
    println!(
        "10^4:1 balls: deepest overlap {deepest:.5} m, light ball at most {highest:.4} m up, \
         heavy ball ends at {:.4} m",
        b.y
    );
    assert!(deepest < 0.01 * radius, "overlap {deepest} m");
    assert!(
        highest < radius * 1.01,
        "the light ball rose to {highest} m"
    );
    assert!(
        (b.y - 3.0 * radius).abs() < 0.01 * radius,
        "heavy ball at {b}"
    );
    assert!(
        (a - DVec3::new(0.0, radius, 0.0)).length() < 0.01 * radius,
        "light ball at {a}"
    );
}

/// A 1 m chain of ten 0.1 m links (1 kg particles) pinned at the top with a
/// weight of `ratio` kg at its end, long-range attachments on, stepped 5 s
/// at 60 Hz; returns the worst stretch over the last second, of the whole
/// chain (distance from the pin to the weight over 1 m, minus one) or of any
/// link. Without attachments: 4.57 at 10³ (10 iterations), 120.6 at 10⁶ (20).
fn chain_stretch(ratio: f64, iterations: u32) -> f64 {
    let mut w = world(iterations);
    let top = DVec3::new(0.0, 2.0, 0.0);
    let desc = RopeDesc {
        link: Link::Rod,
        pin_start: true,
        long_range: true,
        ..RopeDesc::new(top, top - DVec3::new(0.0, 1.0, 0.0), 10, 10.0)
    };
    let chain = builders::rope_body(&mut w, &desc, Some("chain".into())).expect("chain");
    let end = *chain.particles.last().expect("end");
    w.set_mass(end, ratio).expect("weight");
    let mut worst = 0.0f64;
    for step in 0..300 {
        w.step();
        if step >= 240 {
            let length = (w.position(end).expect("end") - top).length();
            worst = worst.max(length - 1.0);
            for pair in chain.particles.windows(2) {
                let link =
                    (w.position(pair[0]).expect("a") - w.position(pair[1]).expect("b")).length();
                worst = worst.max(link / 0.1 - 1.0);
            }
        }
    }
    worst
}

#[test]
fn a_weight_a_thousand_times_a_link_stretches_a_chain_under_one_percent() {
    for iterations in [1, 10, 20] {
        let stretch = chain_stretch(1.0e3, iterations);
        println!("10^3:1 chain, {iterations} iterations: stretch {stretch:.5}");
        assert!(stretch < 0.01, "{iterations} iterations: stretch {stretch}");
    }
}

#[test]
fn a_weight_a_million_times_a_link_stretches_a_chain_under_ten_percent() {
    let stretch = chain_stretch(1.0e6, 20);
    println!("10^6:1 chain, 20 iterations: stretch {stretch:.5}");
    assert!(stretch < 0.1, "stretch {stretch}");
}
