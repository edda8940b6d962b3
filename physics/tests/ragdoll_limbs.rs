//! Ragdoll limbs against each other and against rigid boxes: capsule limbs
//! of different collision groups meet along their whole length, not only at
//! their particles.

use quiver_physics::bodies::BodyKind;
use quiver_physics::builders::{RagdollDesc, ragdoll};
use quiver_physics::{
    DQuat, DVec3, ParticleDesc, ParticleId, SolverSettings, World, WorldSettings,
};

/// The ragdoll library scene's solver: 4 substeps of 10 iterations at 60 Hz.
fn world() -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: 10,
            substeps: 4,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut w = World::new(settings, 1.0 / 60.0).expect("valid settings");
    w.add_plane(DVec3::ZERO, DVec3::Y, None).expect("ground");
    w
}

/// A 0.6 m limb of radius 0.05 from `a` to `b`, as its own body.
fn limb(w: &mut World, a: DVec3, b: DVec3, with_capsule: bool) -> [ParticleId; 2] {
    let ends = [a, b].map(|p| {
        w.add_particle(ParticleDesc::new(p, 1.0).with_radius(0.05))
            .expect("particle")
    });
    w.add_distance(ends[0], ends[1], None).expect("rod");
    let body = w.add_body(BodyKind::Ragdoll, &ends, None).expect("body");
    if with_capsule {
        w.add_limbs(body, &[ends]).expect("limb");
    }
    ends
}

fn height(w: &World, l: [ParticleId; 2]) -> f64 {
    l.iter()
        .map(|&p| w.position(p).expect("particle").y)
        .sum::<f64>()
        / 2.0
}

/// One limb dropped across another lying on the ground, crossing at their
/// middles where no particles meet: it rests on top as a capsule, and falls
/// through without the capsule contact.
#[test]
fn a_limb_dropped_across_another_rests_on_it() {
    let mut rest = [0.0; 2];
    for (k, with_capsule) in [true, false].into_iter().enumerate() {
        let mut w = world();
        let lower = DVec3::new(0.0, 0.05, 0.0);
        limb(
            &mut w,
            lower - DVec3::X * 0.3,
            lower + DVec3::X * 0.3,
            with_capsule,
        );
        let upper = DVec3::new(0.0, 0.5, 0.0);
        let top = limb(
            &mut w,
            upper - DVec3::Z * 0.3,
            upper + DVec3::Z * 0.3,
            with_capsule,
        );
        for _ in 0..120 {
            w.step();
        }
        rest[k] = height(&w, top);
    }
    assert!((rest[0] - 0.15).abs() < 1.0e-3, "capsules: {}", rest[0]);
    assert!(rest[1] < 0.06, "particles only: {}", rest[1]);
}

/// Limbs of the same collision group do not meet: the upper limb, put in
/// the lower one's group, falls through it.
#[test]
fn limbs_of_one_group_pass_through_each_other() {
    let mut w = world();
    let lower = DVec3::new(0.0, 0.05, 0.0);
    let bottom = limb(&mut w, lower - DVec3::X * 0.3, lower + DVec3::X * 0.3, true);
    let upper = DVec3::new(0.0, 0.5, 0.0);
    let top = limb(&mut w, upper - DVec3::Z * 0.3, upper + DVec3::Z * 0.3, true);
    for p in top {
        w.set_collision_group(p, 1).expect("group");
    }
    for p in bottom {
        w.set_collision_group(p, 1).expect("group");
    }
    for _ in 0..120 {
        w.step();
    }
    assert!(height(&w, top) < 0.06, "{}", height(&w, top));
}

#[test]
fn limbs_must_be_the_bodys_particles() {
    let mut w = world();
    let a = limb(&mut w, DVec3::ZERO, DVec3::X, false);
    let b = limb(&mut w, DVec3::Y, DVec3::ONE, false);
    let error = w
        .add_limbs(quiver_physics::bodies::BodyId(0), &[[a[0], b[0]]])
        .expect_err("particle of another body");
    assert!(error.to_string().contains("not in body 0"), "{error}");
}

/// Deepest overlap of two limbs, each the union of the balls centred on its
/// axis with radius linear between its particles' radii: the largest
/// `r_a(s) + r_b(t) - |x_a(s) - x_b(t)|` over both axis parameters, found on a
/// grid over `(s, t)` refined twice around its best point. Returns it with
/// the `(s, t)` where it is deepest.
fn capsule_overlap(w: &World, a: [ParticleId; 2], b: [ParticleId; 2]) -> (f64, f64, f64) {
    let p = w.particles();
    let at = |q: ParticleId| (p.positions()[q.0 as usize], p.radii()[q.0 as usize]);
    let ((a0, ra0), (a1, ra1), (b0, rb0), (b1, rb1)) = (at(a[0]), at(a[1]), at(b[0]), at(b[1]));
    let overlap = |s: f64, t: f64| {
        ra0 + (ra1 - ra0) * s + rb0 + (rb1 - rb0) * t - (a0.lerp(a1, s) - b0.lerp(b1, t)).length()
    };
    let mut best = (f64::NEG_INFINITY, 0.5, 0.5);
    let mut span = 0.5;
    for _ in 0..3 {
        let (cs, ct) = (best.1, best.2);
        for i in 0..=40 {
            for j in 0..=40 {
                let s = (cs + span * (i as f64 / 20.0 - 1.0)).clamp(0.0, 1.0);
                let t = (ct + span * (j as f64 / 20.0 - 1.0)).clamp(0.0, 1.0);
                let o = overlap(s, t);
                if o > best.0 {
                    best = (o, s, t);
                }
            }
        }
        span /= 10.0;
    }
    best
}

/// The capsule limbs the builder gave a ragdoll.
fn limbs_of(w: &World, r: &quiver_physics::builders::Ragdoll) -> Vec<[ParticleId; 2]> {
    let body = w.bodies().get(r.built.body).expect("ragdoll body");
    assert_eq!(
        body.limbs.len(),
        8,
        "two arms and two legs of two limbs each"
    );
    body.limbs
        .iter()
        .map(|&[a, b]| [ParticleId(a), ParticleId(b)])
        .collect()
}

/// A ragdoll dropped crosswise onto another lying on the ground: over the
/// whole fall and settling, no limb of one overlaps a limb of the other by
/// more than 1% of the thinner limb's thickness.
#[test]
fn two_ragdolls_dropped_onto_each_other_keep_their_limbs_apart() {
    let cases = [
        DQuat::from_rotation_y(90f64.to_radians()),
        DQuat::from_rotation_y(35f64.to_radians()),
        DQuat::from_rotation_y(170f64.to_radians()) * DQuat::from_rotation_z(0.3),
    ];
    for (case, turn) in cases.into_iter().enumerate() {
        let mut w = world();
        let lying = DQuat::from_rotation_x(-90f64.to_radians());
        let mut lower = RagdollDesc::new(DVec3::new(0.0, 0.12, 0.0), 70.0);
        lower.rotation = lying;
        let lower = ragdoll(&mut w, &lower, None).expect("lower");
        let mut upper = RagdollDesc::new(DVec3::new(0.0, 0.9, -0.3), 70.0);
        upper.rotation = turn * lying;
        let upper = ragdoll(&mut w, &upper, None).expect("upper");
        let (la, lb) = (limbs_of(&w, &lower), limbs_of(&w, &upper));
        let mut worst = (f64::NEG_INFINITY, 0, 0, 0, 0.0, 0.0);
        for step in 0..240 {
            w.step();
            for (i, &a) in la.iter().enumerate() {
                for (j, &b) in lb.iter().enumerate() {
                    let p = w.particles();
                    let thin = 2.0
                        * a.iter()
                            .chain(&b)
                            .map(|q| p.radii()[q.0 as usize])
                            .fold(f64::INFINITY, f64::min);
                    let (overlap, s, t) = capsule_overlap(&w, a, b);
                    if overlap / thin > worst.0 {
                        worst = (overlap / thin, step, i, j, s, t);
                    }
                }
            }
        }
        println!(
            "case {case}: deepest limb overlap {:.4} of the thickness (step {}, limbs {} and {} at {:.2}, {:.2})",
            worst.0, worst.1, worst.2, worst.3, worst.4, worst.5
        );
        assert!(worst.0 < 0.01, "case {case}: {worst:?}");
        assert!(
            worst.0 > -0.5,
            "case {case}: the limbs never came close: {worst:?}"
        );
    }
}

/// A ragdoll whose particles are each put in no group (so its own limbs
/// meet, except those joined at a joint) dropped head first: as it folds
/// onto itself no two unjoined limbs overlap by more than 1% of the thinner
/// one's thickness.
#[test]
fn a_ragdoll_folding_onto_itself_keeps_unjoined_limbs_apart() {
    let mut w = world();
    let mut desc = RagdollDesc::new(DVec3::new(0.0, 1.6, 0.0), 70.0);
    desc.rotation = DQuat::from_rotation_x(170f64.to_radians());
    let r = ragdoll(&mut w, &desc, None).expect("ragdoll");
    for &p in &r.built.particles {
        w.set_collision_group(p, 0).expect("group");
    }
    let limbs = limbs_of(&w, &r);
    let mut worst = (f64::NEG_INFINITY, 0, 0, 0);
    for step in 0..240 {
        w.step();
        for (i, &a) in limbs.iter().enumerate() {
            for (j, &b) in limbs.iter().enumerate().skip(i + 1) {
                if a.iter().any(|p| b.contains(p)) {
                    continue;
                }
                let p = w.particles();
                let thin = 2.0
                    * a.iter()
                        .chain(&b)
                        .map(|q| p.radii()[q.0 as usize])
                        .fold(f64::INFINITY, f64::min);
                let relative = capsule_overlap(&w, a, b).0 / thin;
                if relative > worst.0 {
                    worst = (relative, step, i, j);
                }
            }
        }
    }
    println!(
        "folding: deepest overlap {:.4} of the thickness (step {}, limbs {} and {})",
        worst.0, worst.1, worst.2, worst.3
    );
    assert!(worst.0 < 0.01, "{worst:?}");
    assert!(worst.0 > -0.5, "the limbs never came close: {worst:?}");
}

/// A 0.8 m limb dropped across the top of a 0.5 m box, its particles beyond
/// the box on both sides: it rests on the box's two edges along its length
/// at every yaw of the box (its axis one radius above the top face), and
/// falls through the box when it meets hulls at its end particles alone.
#[test]
fn a_limb_lying_across_a_box_rests_on_its_edges() {
    for (yaw, with_capsule) in [(0.0, true), (30.0, true), (0.0, false)] {
        let mut w = world();
        let turned = DQuat::from_rotation_y(f64::to_radians(yaw));
        w.add_box(
            DVec3::new(0.0, 0.25, 0.0),
            DVec3::splat(0.25),
            turned,
            1.0,
            quiver_physics::Material::default(),
        )
        .expect("box");
        let above = DVec3::new(0.0, 0.6, 0.0);
        let ends = limb(
            &mut w,
            above - DVec3::X * 0.4,
            above + DVec3::X * 0.4,
            with_capsule,
        );
        let mut lowest = f64::INFINITY;
        for _ in 0..120 {
            w.step();
            lowest = lowest.min(height(&w, ends));
        }
        let end = height(&w, ends);
        println!(
            "limb across a box at yaw {yaw}°, capsule contacts {with_capsule}: \
             lowest {lowest:.4} m, end {end:.4} m (on the box: 0.55)"
        );
        if with_capsule {
            // Sunk below its rest on the edges by at most 2% of its radius.
            assert!(lowest > 0.55 - 0.001, "the limb sank to {lowest}");
            assert!((end - 0.55).abs() < 0.001, "the limb ended at {end}");
        } else {
            assert!(end < 0.1, "particles alone: the limb ended at {end}");
        }
    }
}
