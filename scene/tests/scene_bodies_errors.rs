//! Bad `[[body]]`, `[[collider]]`, `[collision]`, `[sleep]` and `[avatar]`
//! input: each error names the field and the reason.

use quiver_scene::Scene;

/// The error of parsing, else of building, `text`.
fn error(text: &str) -> String {
    match Scene::from_str(text, "s.toml") {
        Err(e) => e.to_string(),
        Ok(scene) => match scene.build() {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted:\n{text}"),
        },
    }
}

fn expect(text: &str, field: &str, reason: &str) {
    let message = error(text);
    assert!(
        message.starts_with(&format!("s.toml: {field}")),
        "expected field {field} in: {message}"
    );
    assert!(
        message.contains(reason),
        "expected `{reason}` in: {message}"
    );
}

#[test]
fn unknown_body_kind_and_key() {
    expect(
        "[[body]]\nkind = \"blob\"\nmass = 1\n",
        "body[0].kind",
        "unknown variant `blob`",
    );
    expect(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = 1\ncolour = \"red\"\n",
        "body[0].colour",
        "unknown field `colour`",
    );
}

#[test]
fn a_key_of_another_kind_is_named() {
    expect(
        "[[body]]\nkind = \"sphere\"\nposition = [0, 1, 0]\nradius = 0.5\nmass = 1\nsegments = 3\n",
        "body[0].segments",
        "`segments` is not a key of a sphere body",
    );
}

#[test]
fn a_missing_key_is_named() {
    expect(
        "[[body]]\nkind = \"rope\"\nstart = [0, 1, 0]\nend = [1, 1, 0]\nmass = 1\n",
        "body[0].segments",
        "missing: a rope body needs start, end, segments, mass",
    );
}

#[test]
fn invalid_body_values_name_their_field() {
    expect(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 0, 1]\nmass = 1\n",
        "body[0].half_extents",
        "must be positive",
    );
    expect(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = -1\n",
        "body[0].mass",
        "out of range",
    );
    expect(
        "[[body]]\nkind = \"rope\"\nstart = [0, 1, 0]\nend = [1, 1, 0]\nsegments = 0\nmass = 1\n",
        "body[0].segments",
        "out of range",
    );
    expect(
        "[[body]]\nkind = \"rope\"\nstart = [0, 1, 0]\nend = [0, 1, 0]\nsegments = 4\nmass = 1\n",
        "body[0].end",
        "start and end are the same point",
    );
    expect(
        "[[body]]\nkind = \"balloon\"\nposition = [0, 1, 0]\nradius = 0.5\nmass = 1\nsubdivisions = 9\n",
        "body[0].subdivisions",
        "0 to 5",
    );
    expect(
        "[[body]]\nkind = \"balloon\"\nposition = [0, 1, 0]\nradius = 0.5\nmass = 1\ndeformation_damping = 2\n",
        "body[0].deformation_damping",
        "0 to 1",
    );
    expect(
        "[[body]]\nkind = \"convex\"\npoints = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]\nmass = 1\n",
        "body[0].points",
        "no convex hull",
    );
    expect(
        "[[body]]\nkind = \"cubes\"\ncount = 4\nsize = 1\nspacing = 1\nmass = 1\n",
        "body[0].spacing",
        "size × √3",
    );
    expect(
        "[[body]]\nkind = \"ragdoll\"\nposition = [0, 1, 0]\nmass = 70\nmin_joint_angle = 200\n",
        "body[0].min_joint_angle",
        "0 to 180 degrees",
    );
    expect(
        "[[body]]\nkind = \"soft_box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = 1\nstiffness = -5\n",
        "body[0].stiffness",
        "out of range",
    );
}

#[test]
fn rotations_and_materials() {
    expect(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = 1\nrotation = [0, 0, 0, 0]\n",
        "body[0].rotation",
        "must be finite and not zero",
    );
    expect(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = 1\nrotation = [0, 0, 0, 1]\nrotation_degrees = [0, 45, 0]\n",
        "body[0].rotation_degrees",
        "not both",
    );
    expect(
        "[[body]]\nkind = \"sphere\"\nposition = [0, 1, 0]\nradius = 1\nmass = 1\nmaterial = { restitution = 2 }\n",
        "body[0].material.restitution",
        "0 to 1",
    );
    expect(
        "[[body]]\nkind = \"sphere\"\nposition = [0, 1, 0]\nradius = 1\nmass = 1\nmaterial = { grip = 2 }\n",
        "body[0].material.grip",
        "unknown field `grip`",
    );
}

#[test]
fn bad_colliders() {
    expect(
        "[[collider]]\nkind = \"torus\"\n",
        "collider[0].kind",
        "unknown variant `torus`",
    );
    expect(
        "[[collider]]\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]\n",
        "collider[0].normal",
        "zero length",
    );
    expect(
        "[[collider]]\nkind = \"sphere\"\ncenter = [0, 0, 0]\n",
        "collider[0].radius",
        "missing: a sphere collider needs center, radius",
    );
    expect(
        "[[collider]]\nkind = \"capsule\"\na = [0, 0, 0]\nb = [0, 1, 0]\nradius = -1\n",
        "collider[0].radius",
        "positive",
    );
    expect(
        "[[collider]]\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nradius = 1\n",
        "collider[0].radius",
        "`radius` is not a key of a plane collider",
    );
    expect(
        "[[collider]]\nkind = \"box\"\ncenter = [0, 0, 0]\nhalf_extents = [1, -1, 1]\n",
        "collider[0].half_extents",
        "positive",
    );
}

#[test]
fn bad_collision_settings() {
    expect(
        "[collision]\nmargin = -1\n",
        "collision.margin",
        "out of range",
    );
    expect(
        "[collision]\nrestitution_threshold = -1\n",
        "collision.restitution_threshold",
        "out of range",
    );
    expect(
        "[collision]\nsticky = true\n",
        "collision.sticky",
        "unknown field",
    );
}

#[test]
fn bad_sleep_settings() {
    expect("[sleep]\nvelocity = -1\n", "sleep.velocity", "out of range");
    expect(
        "[sleep]\ndisplacement = nan\n",
        "sleep.displacement",
        "must be finite",
    );
    expect("[sleep]\ntime = 0\n", "sleep.time", "out of range");
    expect("[sleep]\nenabled = 1\n", "sleep.enabled", "invalid type");
    expect("[sleep]\nnap = true\n", "sleep.nap", "unknown field");
}

#[test]
fn sleep_settings_come_from_the_file_onto_the_defaults() {
    let scene = Scene::from_str("[sleep]\ntime = 2.0\n", "s.toml").expect("parses");
    let expected = quiver_physics::SleepSettings {
        time: 2.0,
        ..Default::default()
    };
    assert_eq!(*scene.sleep(), expected);
    let world = scene.build().expect("builds");
    assert_eq!(*world.sleep_settings(), expected);
    let off = Scene::from_str("[sleep]\nenabled = false\n", "s.toml").expect("parses");
    assert!(!off.build().expect("builds").sleep_settings().enabled);
}

#[test]
fn bad_avatars() {
    let avatar = |extra: &str| {
        format!(
            "[avatar]\nshape = \"capsule\"\nradius = 0.4\nmass = 80\nspawn = [[0, 1, 0]]\n{extra}"
        )
    };
    expect(
        &avatar(""),
        "avatar.height",
        "missing: a capsule avatar needs its total height",
    );
    expect(
        &avatar("height = 0.5\n"),
        "avatar.height",
        "must exceed the diameter",
    );
    expect(
        "[avatar]\nshape = \"sphere\"\nradius = 0.4\nheight = 2\nmass = 80\nspawn = [[0, 1, 0]]\n",
        "avatar.height",
        "a sphere avatar has no height",
    );
    expect(
        "[avatar]\nshape = \"sphere\"\nradius = 0.4\nmass = 80\nspawn = []\n",
        "avatar.spawn",
        "at least one spawn point",
    );
    expect(
        &avatar("height = 1.8\nmax_players = 0\n"),
        "avatar.max_players",
        "out of range",
    );
    expect(
        "[avatar]\nshape = \"sphere\"\nradius = -1\nmass = 80\nspawn = [[0, 1, 0]]\n",
        "avatar.radius",
        "greater than 0",
    );
}

#[test]
fn a_good_scene_with_every_table_parses_and_builds() {
    let text = r#"
[collision]
margin = 0.3

[[collider]]
kind = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]

[[collider]]
kind = "box"
center = [3, 0.5, 0]
half_extents = [0.5, 0.5, 0.5]
rotation_degrees = [0, 45, 0]
material = { static_friction = 0.9 }

[[body]]
kind = "tetrahedron"
position = [0, 2, 0]
size = 0.5
mass = 1

[[body]]
kind = "soft_box"
position = [2, 2, 0]
half_extents = [0.3, 0.3, 0.3]
mass = 2
stiffness = 500
damping = 1

[avatar]
shape = "sphere"
radius = 0.5
mass = 60
spawn = [[0, 1, 5], [5, 1, 0]]
"#;
    let scene = Scene::from_str(text, "s.toml").expect("parses");
    assert_eq!(scene.bodies().len(), 2);
    assert_eq!(scene.colliders().len(), 2);
    assert_eq!(scene.collision().margin, 0.3);
    let avatar = scene.avatar().expect("avatar");
    assert_eq!(avatar.spawn.len(), 2);
    assert_eq!(avatar.max_players, 64);
    let mut world = scene.build().expect("builds");
    assert_eq!(world.particle_count(), 4 + 8);
    assert_eq!(world.springs().map(|s| s.len()), Some(28));
    for _ in 0..60 {
        world.step();
    }
    assert!(world.particles().positions().iter().all(|p| p.is_finite()));
}
