//! Ropes and chains from the builders keep their pinned ends and their links.

use quiver_physics::builders::{self, ClothDesc, ClothPin, Link, RopeDesc};
use quiver_physics::{DVec3, World, WorldSettings};

fn world() -> World {
    World::new(WorldSettings::default(), 1.0 / 60.0).expect("world")
}

#[test]
fn rope_and_chain_pinned_at_both_ends_keep_their_ends() {
    for link in [Link::Rod, Link::Chain] {
        let mut w = world();
        let (start, end) = (DVec3::new(-2.0, 3.0, 0.0), DVec3::new(2.0, 3.0, 0.0));
        let desc = RopeDesc {
            link,
            slack: if link == Link::Chain { 0.05 } else { 0.0 },
            pin_start: true,
            pin_end: true,
            ..RopeDesc::new(start, end, 20, 2.0)
        };
        let rope = builders::rope_body(&mut w, &desc, Some("bridge".into())).expect("rope");
        assert_eq!(rope.particles.len(), 21);
        let mut lowest = f64::INFINITY;
        for _ in 0..240 {
            w.step();
            let first = w.position(rope.particles[0]).expect("first");
            let last = w.position(rope.particles[20]).expect("last");
            assert_eq!(first, start, "{link:?}: the start moved");
            assert_eq!(last, end, "{link:?}: the end moved");
            lowest = lowest.min(w.position(rope.particles[10]).expect("middle").y);
        }
        assert!(
            lowest < 3.0 && lowest.is_finite(),
            "{link:?}: middle at {lowest}"
        );
        // A taut rope of rods pinned at both ends cannot sag without stretching
        // (the constraints contradict each other under gravity); only the slack
        // chain has a solution, and it must keep its links.
        if link == Link::Rod {
            continue;
        }
        let spacing = 0.2 * 1.05;
        let longest = rope
            .particles
            .windows(2)
            .map(|p| (w.position(p[0]).expect("a") - w.position(p[1]).expect("b")).length())
            .fold(0.0, f64::max);
        println!("{link:?}: middle sagged to {lowest:.3} m, longest link {longest:.4} m");
        // Sanity bound: 10 iterations leave a 20-link chain a few % long (measured 4%).
        assert!(longest < spacing * 1.1, "a link stretched to {longest} m");
        assert!(lowest < 2.8, "the slack chain did not sag: {lowest}");
    }
}

#[test]
fn rope_with_a_free_end_swings_down_from_its_pin() {
    let mut w = world();
    let desc = RopeDesc {
        pin_start: true,
        particle_radius: 0.02,
        ..RopeDesc::new(
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::new(1.0, 3.0, 0.0),
            10,
            1.0,
        )
    };
    let rope = builders::rope_body(&mut w, &desc, None).expect("rope");
    for _ in 0..120 {
        w.step();
    }
    let tip = w.position(rope.particles[10]).expect("tip");
    assert_eq!(w.position(rope.particles[0]).expect("pin"), desc.start);
    assert!(tip.y < 2.5, "the free end did not swing down: {tip}");
    assert!(
        (tip - desc.start).length() <= 1.0 + 1e-3,
        "rope stretched: {tip}"
    );
}

#[test]
fn cloth_pinned_along_an_edge_hangs_from_it() {
    let settings = WorldSettings {
        damping: 0.5,
        ..WorldSettings::default()
    };
    let mut w = World::new(settings, 1.0 / 60.0).expect("world");
    let desc = ClothDesc {
        along: DVec3::NEG_Y,
        across: DVec3::X,
        pin: ClothPin::Edge,
        // In its own (vertical) plane a sheet with shear rods is rigid.
        shear: false,
        ..ClothDesc::new(DVec3::new(0.0, 3.0, 0.0), 6, 8, 0.1, 0.3)
    };
    let cloth = builders::cloth_body(&mut w, &desc, None).expect("cloth");
    let pinned: Vec<DVec3> = cloth.particles[..6]
        .iter()
        .map(|&p| w.position(p).expect("pinned"))
        .collect();
    for _ in 0..180 {
        w.step();
    }
    for (k, &p) in cloth.particles[..6].iter().enumerate() {
        assert_eq!(w.position(p).expect("pinned"), pinned[k]);
    }
    let far = w
        .position(cloth.particles[cloth.particles.len() - 1])
        .expect("far");
    // It started level with the bottom of the pinned edge (y = 2.5), 0.7 m out.
    assert!(far.y < 2.2, "the free corner did not fall: {far}");
}
