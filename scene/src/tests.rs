//! Scene parsing and building: every key and kind is read and built, the
//! built-in scenes load and run. Bad input is in `tests_bad_input.rs`.

use glam::DVec3;

use super::{Scene, SceneConstraint, SceneError, library};
use quiver_physics::ParticleId;
use quiver_physics::constraints::ConstraintKind;
use quiver_physics::{ConstraintOrder, SolverKind};

/// Four particles (a square in the x-y plane, then one above it), the last two named.
const PARTICLES: &str = r#"
[[particle]]
position = [0, 0, 0]
mass = 1

[[particle]]
position = [1, 0, 0]
mass = 1

[[particle]]
name = "c"
position = [1, 1, 0]
mass = 1

[[particle]]
name = "d"
position = [0, 0, 1]
mass = 0
"#;

pub(super) fn with_particles(rest: &str) -> String {
    format!("{PARTICLES}\n{rest}")
}

fn build(text: &str) -> quiver_physics::World {
    let scene = Scene::from_str(text, "test.toml").expect("scene parses");
    scene.build().expect("scene builds")
}

#[test]
fn empty_scene_has_default_world() {
    let scene = Scene::from_str("", "empty").expect("empty scene parses");
    assert_eq!(scene.dt(), 1.0 / 60.0);
    assert_eq!(scene.settings(), &quiver_physics::WorldSettings::default());
    let world = scene.build().expect("builds");
    assert_eq!(world.particle_count(), 0);
}

#[test]
fn world_table_maps_onto_settings() {
    let scene = Scene::from_str(
        r#"
[world]
name = "w"
description = "d"
gravity = [0, -1.5, 0]
dt = 0.01
iterations = 7
tolerance = 0.001
substeps = 3
damping = 0.25
solver = "jacobi"
order = "most-violated-first"
relaxation = 1.5
dt_correction = "seed"
"#,
        "w.toml",
    )
    .expect("parses");
    assert_eq!(scene.name(), Some("w"));
    assert_eq!(scene.description(), Some("d"));
    assert_eq!(scene.dt(), 0.01);
    let s = scene.settings();
    assert_eq!(s.gravity, DVec3::new(0.0, -1.5, 0.0));
    assert_eq!(s.damping, 0.25);
    assert_eq!(s.solver.iterations, 7);
    assert_eq!(s.solver.tolerance, 0.001);
    assert_eq!(s.solver.substeps, 3);
    assert_eq!(s.solver.solver, SolverKind::Jacobi);
    assert_eq!(s.solver.order, ConstraintOrder::MostViolatedFirst);
    assert_eq!(s.solver.relaxation, 1.5);
    assert_eq!(s.dt_correction, quiver_physics::DtCorrection::Seed);
    let world = scene.build().expect("builds");
    assert_eq!(world.dt(), 0.01);
    assert_eq!(world.settings(), s);
}

#[test]
fn particles_keep_their_attributes_and_names() {
    let scene = Scene::from_str(
        &with_particles(
            r#"
[[particle]]
name = "fast"
position = [0, 5, 0]
mass = 2
velocity = [3, 0, 0]
radius = 0.25
drag = 0.5
"#,
        ),
        "p.toml",
    )
    .expect("parses");
    assert_eq!(scene.particle_count(), 5);
    assert_eq!(scene.particle_id("fast"), Some(ParticleId(4)));
    assert_eq!(scene.particle_id("c"), Some(ParticleId(2)));
    assert_eq!(scene.particle_id("nobody"), None);
    assert_eq!(scene.particle_name(ParticleId(3)), Some("d"));
    assert_eq!(scene.particle_name(ParticleId(0)), None);
    let names: Vec<_> = scene.particle_names().collect();
    assert_eq!(
        names,
        vec![
            ("c", ParticleId(2)),
            ("d", ParticleId(3)),
            ("fast", ParticleId(4))
        ]
    );
    let desc = scene.particles()[4].desc;
    assert_eq!(desc.radius, 0.25);
    assert_eq!(desc.drag, 0.5);
    let world = scene.build().expect("builds");
    assert_eq!(
        world.particles().inverse_masses()[3],
        0.0,
        "mass 0 is immovable"
    );
    assert_eq!(world.particles().inverse_masses()[4], 0.5);
    let v = world.velocity(ParticleId(4)).expect("particle exists");
    assert!(
        (v - DVec3::new(3.0, 0.0, 0.0)).length() < 0.1,
        "velocity {v}"
    );
}

#[test]
fn every_constraint_kind_parses_and_builds() {
    let cases: &[(&str, ConstraintKind)] = &[
        (
            "kind = \"distance\"\na = 0\nb = \"c\"\nlength = 2",
            ConstraintKind::Distance,
        ),
        (
            "kind = \"min_distance\"\na = 0\nb = 1",
            ConstraintKind::MinDistance,
        ),
        (
            "kind = \"max_distance\"\na = 0\nb = 1\nlength = 3",
            ConstraintKind::MaxDistance,
        ),
        (
            "kind = \"pin\"\nparticle = 1\nposition = [1, 2, 3]",
            ConstraintKind::Pin,
        ),
        ("kind = \"pin\"\nparticle = \"c\"", ConstraintKind::Pin),
        (
            "kind = \"plane\"\npoint = [0, -1, 0]\nnormal = [0, 2, 0]",
            ConstraintKind::Plane,
        ),
        (
            "kind = \"plane\"\npoint = [0, -1, 0]\nnormal = [0, 1, 0]\nparticles = [0, \"c\"]",
            ConstraintKind::Plane,
        ),
        (
            "kind = \"angle\"\na = 0\nb = 1\nc = \"c\"\nmin = 30\nmax = 120",
            ConstraintKind::Angle,
        ),
        (
            "kind = \"coplanar\"\nparticles = [0, 1, 2, \"d\"]",
            ConstraintKind::Coplanar,
        ),
        (
            "kind = \"collinear\"\nparticles = [0, 1, 2]",
            ConstraintKind::Collinear,
        ),
        (
            "kind = \"volume\"\nparticles = [0, 1, 2, 3]",
            ConstraintKind::Volume,
        ),
        (
            "kind = \"volume\"\nparticles = [0, 1, 2, 3]\ntetrahedra = [[0, 1, 2, 3]]\nvolume = 0.5",
            ConstraintKind::Volume,
        ),
    ];
    for (body, kind) in cases {
        let text = with_particles(&format!("[[constraint]]\n{body}\n"));
        let world = build(&text);
        assert_eq!(
            world.constraints().kinds(),
            vec![kind.name()],
            "for:\n{body}"
        );
    }
}

#[test]
fn angles_are_degrees_in_the_file_and_radians_in_the_scene() {
    let text = with_particles("[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 2\nmin = 90\n");
    let scene = Scene::from_str(&text, "a.toml").expect("parses");
    let SceneConstraint::Angle { min, max, .. } = scene.constraints()[0] else {
        panic!("not an angle: {:?}", scene.constraints()[0]);
    };
    assert!((min - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert!(
        (max - std::f64::consts::PI).abs() < 1e-15,
        "max defaults to 180 degrees"
    );
}

#[test]
fn an_absent_length_is_the_starting_distance() {
    let text = with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = \"c\"\n");
    let mut world = build(&text);
    assert!(world.max_violation() < 1e-12);
    let text =
        with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = \"c\"\nlength = 1\n");
    let mut world = build(&text);
    assert!((world.max_violation() - (2f64.sqrt() - 1.0)).abs() < 1e-9);
}

#[test]
fn springs_parse_and_build() {
    let text = with_particles(
        "[[spring]]\na = 0\nb = \"c\"\nstiffness = 10\n\n[[spring]]\na = 1\nb = 2\nstiffness = 5\ndamping = 0.5\nlength = 2\n",
    );
    let scene = Scene::from_str(&text, "s.toml").expect("parses");
    assert_eq!(scene.springs().len(), 2);
    assert_eq!(scene.springs()[0].damping, 0.0);
    assert_eq!(scene.springs()[1].length, Some(2.0));
    let world = scene.build().expect("builds");
    assert_eq!(world.springs().map(|s| s.len()), Some(2));
}

#[test]
fn builtin_scenes_build_and_step_without_blowing_up() {
    assert_eq!(library::names().next(), Some(library::DEFAULT));
    for name in library::names() {
        let text = library::builtin(name).expect("listed scenes exist");
        let scene = Scene::from_str(text, name).expect("built-in scene parses");
        assert_eq!(
            scene.name(),
            Some(name),
            "world.name matches the library name"
        );
        let mut world = scene.build().expect("built-in scene builds");
        assert!(world.particle_count() > 0);
        for _ in 0..120 {
            world.step();
        }
        assert!(
            world.particles().positions().iter().all(|p| p.is_finite()),
            "{name} produced a non-finite position"
        );
        assert!(
            world.max_violation() < 0.05,
            "{name}: violation {}",
            world.max_violation()
        );
    }
}

#[test]
fn mixed_scene_uses_every_kind_and_a_spring() {
    let scene = library::load_scene("mixed").expect("mixed loads");
    let world = scene.build().expect("mixed builds");
    let kinds = world.constraints().kinds();
    for kind in ConstraintKind::all() {
        assert!(kinds.contains(&kind.name()), "mixed lacks {}", kind.name());
    }
    assert!(world.springs().is_some_and(|s| !s.is_empty()));
}

#[test]
fn pendulum_is_released_at_twenty_degrees() {
    let scene = library::load_scene("pendulum").expect("pendulum loads");
    let world = scene.build().expect("builds");
    let pivot = world
        .position(scene.particle_id("pivot").expect("pivot"))
        .expect("exists");
    let bob = world
        .position(scene.particle_id("bob").expect("bob"))
        .expect("exists");
    let d = bob - pivot;
    assert!((d.length() - 1.0).abs() < 1e-12);
    let angle = d.x.atan2(-d.y).to_degrees();
    assert!((angle - 20.0).abs() < 1e-9, "released at {angle} degrees");
}

#[test]
fn unknown_scene_names_list_the_builtins() {
    let e: SceneError = library::load_scene("no-such-scene").expect_err("unknown");
    let message = e.to_string();
    assert!(message.starts_with("no-such-scene: "), "{message}");
    for name in library::names() {
        assert!(message.contains(name), "{name} missing from: {message}");
    }
}

#[test]
fn load_reports_a_missing_file() {
    let e = Scene::load("/nonexistent/dir/scene.toml").expect_err("no file");
    assert_eq!(e.scene, "/nonexistent/dir/scene.toml");
    assert!(e.to_string().contains("cannot read the file"), "{e}");
}

/// A box given `velocity` and `angular_velocity`: each corner moves at
/// `v + ω × r` about the centre, so the box carries `M v` and the angular
/// momentum of a box spinning about its axis, `M (a² + c²) ω` for 8 corner
/// particles about y.
#[test]
fn a_body_starts_with_its_velocity_and_spin() {
    let world = build(
        r#"
[world]
gravity = [0, 0, 0]

[[body]]
kind = "box"
position = [3, 1, 0]
half_extents = [0.5, 0.25, 1.0]
mass = 8
velocity = [1, 0, 0]
angular_velocity = [0, 2, 0]
"#,
    );
    let centre = DVec3::new(3.0, 1.0, 0.0);
    let (mut momentum, mut spin) = (DVec3::ZERO, DVec3::ZERO);
    for i in 0..world.particle_count() {
        let id = ParticleId(i as u32);
        let (p, v) = (
            world.position(id).expect("p"),
            world.velocity(id).expect("v"),
        );
        let expected = DVec3::X + DVec3::new(0.0, 2.0, 0.0).cross(p - centre);
        assert!((v - expected).length() < 1e-12, "{v} vs {expected}");
        momentum += v;
        spin += (p - centre).cross(v);
    }
    assert!(
        (momentum - DVec3::new(8.0, 0.0, 0.0)).length() < 1e-12,
        "{momentum}"
    );
    let expected = DVec3::new(0.0, 8.0 * (0.25 + 1.0) * 2.0, 0.0);
    assert!((spin - expected).length() < 1e-12, "{spin} vs {expected}");
}
