//! Constraints that name a body's particle (`{ body = "crate", particle = 3 }`
//! or a box corner's name): a rope tied to a crate's corner carries the crate,
//! and a reference beyond the body's particles is refused naming the
//! constraint, the body and the range.

use quiver_physics::{DVec3, ParticleId, World};
use quiver_scene::Scene;

/// A 5-segment rope pinned at the origin, running 1 m along x; a 20 cm crate
/// beside its free end, tied to it by a rod `tie`. Bodies: the rope's 6
/// particles are ids 0 to 5, the crate's 8 corners ids 6 to 13.
fn scene(tie: &str) -> String {
    format!(
        r#"
[world]
dt = 0.01
substeps = 4
iterations = 20

[[body]]
kind = "rope"
name = "rope"
start = [0, 0, 0]
end = [1, 0, 0]
segments = 5
mass = 0.5
pin_start = true

[[body]]
kind = "box"
name = "crate"
position = [1.2, -0.1, 0]
half_extents = [0.1, 0.1, 0.1]
mass = 2.0

[[constraint]]
kind = "distance"
a = {{ body = "rope", particle = 5 }}
b = {tie}
"#
    )
}

fn positions(world: &World, ids: std::ops::Range<u32>) -> Vec<DVec3> {
    ids.map(|i| world.position(ParticleId(i)).expect("a particle"))
        .collect()
}

fn centre(points: &[DVec3]) -> DVec3 {
    points.iter().sum::<DVec3>() / points.len() as f64
}

#[test]
fn a_rope_tied_to_a_crates_corner_swings_the_crate() {
    // "-x+y-z" is the crate's corner nearest the rope's end: corner 2.
    for tie in [
        r#"{ body = "crate", particle = "-x+y-z" }"#,
        r#"{ body = 1, particle = 2 }"#,
    ] {
        let scene = Scene::from_str(&scene(tie), "tied.toml").expect("parses");
        let mut world = scene.build().expect("builds");
        let corner = ParticleId(6 + 2);
        let end = ParticleId(5);
        let tie_length =
            (world.position(corner).expect("corner") - world.position(end).expect("end")).length();
        let start = centre(&positions(&world, 6..14));
        let mut lowest = f64::INFINITY;
        for _ in 0..100 {
            world.step();
            lowest = lowest.min(centre(&positions(&world, 6..14)).y);
        }
        let crate_now = centre(&positions(&world, 6..14));
        // Free, the crate would fall 4.9 m in the second and not move in x;
        // tied, it hangs within the rope's reach of the pin (1 m + the tie +
        // the crate's half diagonal) and swings in toward below the pin.
        let reach = 1.0 + tie_length + 0.1 * 3f64.sqrt();
        assert!(
            crate_now.length() <= reach + 0.01,
            "{tie}: the crate is {:.3} m from the pin (reach {reach:.3})",
            crate_now.length()
        );
        assert!(
            lowest > -reach - 0.01,
            "{tie}: the crate fell to {lowest:.3} m"
        );
        assert!(
            crate_now.x < start.x - 0.2,
            "{tie}: the crate's centre went from x = {:.3} to {:.3}",
            start.x,
            crate_now.x
        );
        let stretched =
            (world.position(corner).expect("corner") - world.position(end).expect("end")).length();
        assert!(
            (stretched - tie_length).abs() < 0.01,
            "{tie}: the tie is {stretched:.4} m, made {tie_length:.4} m"
        );
    }
}

#[test]
fn the_same_crate_untied_falls_straight_down() {
    // The check above means something only if the tie is what holds the crate.
    let text = scene(r#"{ body = "crate", particle = 0 }"#).replace(
        "[[constraint]]\nkind = \"distance\"\na = { body = \"rope\", particle = 5 }\nb = { body = \"crate\", particle = 0 }\n",
        "",
    );
    assert!(!text.contains("[[constraint]]"), "the tie was removed");
    let mut world = Scene::from_str(&text, "untied.toml")
        .expect("parses")
        .build()
        .expect("builds");
    let start = centre(&positions(&world, 6..14));
    for _ in 0..100 {
        world.step();
    }
    let now = centre(&positions(&world, 6..14));
    assert!(
        (now.x - start.x).abs() < 1e-9,
        "x {:.3} -> {:.3}",
        start.x,
        now.x
    );
    assert!(now.y < start.y - 4.0, "y {:.3} -> {:.3}", start.y, now.y);
}

fn refusal(tie: &str) -> String {
    let scene = Scene::from_str(&scene(tie), "tied.toml");
    match scene.and_then(|s| s.build()) {
        Ok(_) => panic!("{tie} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn an_index_beyond_the_body_is_refused_with_the_constraint_the_body_and_the_range() {
    assert_eq!(
        refusal(r#"{ body = "crate", particle = 8 }"#),
        "tied.toml: constraint[0].b: particle 8 of body \"crate\" (body[1]) is out of range: \
         the body has 8 particles (0 to 7)"
    );
}

#[test]
fn an_unknown_body_or_corner_is_refused_by_name() {
    assert_eq!(
        refusal(r#"{ body = "barrel", particle = 0 }"#),
        "tied.toml: constraint[0].b: no body is named \"barrel\""
    );
    assert_eq!(
        refusal(r#"{ body = 7, particle = 0 }"#),
        "tied.toml: constraint[0].b: body index 7 is out of range: the scene has 2 bodies (0 to 1)"
    );
    let corner = refusal(r#"{ body = "crate", particle = "+x+q+z" }"#);
    assert!(
        corner.starts_with(
            "tied.toml: constraint[0].b: \"+x+q+z\" is not a corner of box body \"crate\" (body[1])"
        ),
        "{corner}"
    );
    let not_a_box = refusal(r#"{ body = "rope", particle = "+x+y+z" }"#);
    assert!(
        not_a_box.contains(
            "only a box's particles have corner names, and body \"rope\" (body[0]) is not a box"
        ),
        "{not_a_box}"
    );
    let same = refusal(r#"{ body = "rope", particle = 5 }"#);
    assert!(
        same.starts_with("tied.toml: constraint[0].b: is the same particle"),
        "{same}"
    );
}
