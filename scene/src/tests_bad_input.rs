//! Bad scene input: every kind is refused with an error naming the scene, the
//! field path and the reason, and no input makes parsing or building panic.

use super::Scene;
use super::tests::with_particles;

/// Parses and builds `text`, returning the first error as text.
fn error_of(text: &str) -> String {
    let result = Scene::from_str(text, "test.toml").and_then(|scene| scene.build().map(drop));
    match result {
        Ok(()) => panic!("expected an error for:\n{text}"),
        Err(e) => {
            assert_eq!(e.scene, "test.toml");
            e.to_string()
        }
    }
}

/// Asserts that the error for `text` names `field` and contains `reason`.
#[track_caller]
fn assert_error(text: &str, field: &str, reason: &str) {
    let message = error_of(text);
    assert!(
        message.starts_with("test.toml: "),
        "no scene name in: {message}"
    );
    assert!(message.contains(field), "no field `{field}` in: {message}");
    assert!(
        message.contains(reason),
        "no reason `{reason}` in: {message}"
    );
}

#[test]
fn unknown_keys_are_named() {
    assert_error(
        "[world]\nstep = 0.1\n",
        "world.step (line 2, column 1)",
        "unknown field `step`",
    );
    assert_error(
        "[[particle]]\nposition = [0, 0, 0]\nmass = 1\ncolour = \"red\"\n",
        "particle[0].colour",
        "unknown field `colour`",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = 1\nlenght = 1\n"),
        "constraint[0].lenght",
        "unknown field `lenght`",
    );
    assert_error(
        "[[spring]]\na = 0\nb = 1\nstiffness = 1\nk = 2\n",
        "spring[0].k",
        "unknown field `k`",
    );
    assert_error(
        "[scene]\nname = \"x\"\n",
        "test.toml: scene",
        "unknown field `scene`",
    );
}

#[test]
fn an_unknown_dt_correction_is_named() {
    assert_error(
        "[world]\ndt_correction = \"exact\"\n",
        "world.dt_correction",
        "unknown variant `exact`, expected `trajectory` or `seed`",
    );
}

#[test]
fn unknown_kind_is_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"hinge\"\na = 0\nb = 1\n"),
        "constraint[0].kind",
        "unknown variant `hinge`",
    );
}

#[test]
fn unknown_particle_name_is_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = \"foo\"\n"),
        "constraint[0].b",
        "unknown particle name \"foo\"",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"coplanar\"\nparticles = [0, 1, \"c\", \"e\"]\n"),
        "constraint[0].particles[3]",
        "unknown particle name \"e\"",
    );
    assert_error(
        &with_particles("[[spring]]\na = \"zz\"\nb = 1\nstiffness = 1\n"),
        "spring[0].a",
        "unknown particle name \"zz\"",
    );
}

#[test]
fn index_out_of_range_is_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"pin\"\nparticle = 4\n"),
        "constraint[0].particle",
        "particle index 4 is out of range: the scene has 4 particles (0 to 3)",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = -1\nb = 1\n"),
        "constraint[0].a",
        "a particle index (an integer from 0), a particle name (a string) or a body's particle",
    );
    assert_error(
        "[[constraint]]\nkind = \"pin\"\nparticle = 0\n",
        "constraint[0].particle",
        "the scene has no particles",
    );
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"volume\"\nparticles = [0, 1, 2, 3]\ntriangles = [[0, 1, 2], [0, 1, 9]]\n",
        ),
        "constraint[0].triangles[1][2]",
        "out of range",
    );
}

#[test]
fn negative_mass_is_named() {
    assert_error(
        "[[particle]]\nposition = [0, 0, 0]\nmass = 1\n[[particle]]\nposition = [0, 0, 0]\nmass = 1\n[[particle]]\nposition = [0, 0, 0]\nmass = -2\n",
        "particle[2].mass",
        "particle mass = -2 is out of range",
    );
}

#[test]
fn nan_and_infinity_are_named() {
    assert_error(
        "[[particle]]\nposition = [0, nan, 0]\nmass = 1\n",
        "particle[0].position",
        "must be finite, got NaN",
    );
    assert_error(
        "[[particle]]\nposition = [0, 0, 0]\nmass = inf\n",
        "particle[0].mass",
        "must be finite, got inf",
    );
    assert_error(
        "[[particle]]\nposition = [0, 0, 0]\nvelocity = [-inf, 0, 0]\nmass = 1\n",
        "particle[0].velocity",
        "must be finite",
    );
    assert_error(
        "[[body]]\nkind = \"box\"\nposition = [0, 1, 0]\nhalf_extents = [1, 1, 1]\nmass = 1\nangular_velocity = [0, nan, 0]\n",
        "body[0].angular_velocity",
        "must be finite",
    );
    assert_error(
        "[world]\ngravity = [0, nan, 0]\n",
        "world.gravity",
        "must be finite",
    );
    assert_error("[world]\ndt = nan\n", "world.dt", "must be finite, got NaN");
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = 1\nlength = nan\n"),
        "constraint[0].length",
        "must be finite, got NaN",
    );
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"plane\"\npoint = [inf, 0, 0]\nnormal = [0, 1, 0]\n",
        ),
        "constraint[0].point",
        "must be finite",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"pin\"\nparticle = 0\nposition = [0, nan, 0]\n"),
        "constraint[0].position",
        "must be finite",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 2\nmax = nan\n"),
        "constraint[0].max",
        "must be finite",
    );
    assert_error(
        &with_particles("[[spring]]\na = 0\nb = 1\nstiffness = inf\n"),
        "spring[0].stiffness",
        "must be finite, got inf",
    );
    assert_error(
        &with_particles("[[spring]]\na = 0\nb = 1\nstiffness = 1\ndamping = nan\n"),
        "spring[0].damping",
        "must be finite",
    );
}

#[test]
fn bad_steps_are_named() {
    assert_error("[world]\ndt = 0\n", "world.dt", "dt = 0 is out of range");
    assert_error(
        "[world]\ndt = -0.01\n",
        "world.dt",
        "dt = -0.01 is out of range",
    );
    assert_error("[world]\nsubsteps = 0\n", "world.substeps", "out of range");
    assert_error(
        "[world]\niterations = -1\n",
        "world.iterations",
        "invalid value",
    );
    assert_error("[world]\ndamping = 2\n", "world.damping", "out of range");
    assert_error(
        "[world]\nrelaxation = 0\n",
        "world.relaxation",
        "out of range",
    );
    assert_error(
        "[world]\nsolver = \"newton\"\n",
        "world.solver",
        "unknown variant `newton`",
    );
    assert_error(
        "[world]\norder = \"random\"\n",
        "world.order",
        "unknown variant `random`",
    );
}

#[test]
fn bad_angles_are_named() {
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 2\nmin = 120\nmax = 60\n",
        ),
        "constraint[0].min",
        "min (120 degrees) is greater than max (60 degrees)",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 2\nmax = 200\n"),
        "constraint[0].max",
        "200 degrees is out of range",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 2\n"),
        "constraint[0].min",
        "needs min or max",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"angle\"\na = 0\nb = 1\nc = 0\nmin = 10\n"),
        "constraint[0].c",
        "is the same particle (0) as a",
    );
}

#[test]
fn zero_plane_normal_is_named() {
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]\n",
        ),
        "constraint[0].normal",
        "normal has zero length",
    );
}

#[test]
fn fields_of_another_kind_are_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = 1\nmin = 10\n"),
        "constraint[0].min",
        "`min` is not a key of a distance constraint (its keys: kind, a, b, length)",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"pin\"\nparticle = 0\nparticles = [1]\n"),
        "constraint[0].particles",
        "is not a key of a pin constraint",
    );
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"coplanar\"\nparticles = [0, 1, 2, 3]\nnormal = [0, 1, 0]\n",
        ),
        "constraint[0].normal",
        "is not a key of a coplanar constraint",
    );
}

#[test]
fn missing_fields_are_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\n"),
        "constraint[0].b",
        "missing: a distance constraint needs a, b",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"plane\"\npoint = [0, 0, 0]\n"),
        "constraint[0].normal",
        "missing",
    );
    assert_error(
        "[[particle]]\nposition = [0, 0, 0]\n",
        "particle[0]",
        "missing field `mass`",
    );
    assert_error(
        &with_particles("[[constraint]]\na = 0\n"),
        "constraint[0]",
        "missing field `kind`",
    );
}

#[test]
fn bad_shapes_are_named() {
    assert_error(
        &with_particles("[[constraint]]\nkind = \"collinear\"\nparticles = [0, 1]\n"),
        "constraint[0].particles",
        "needs at least 3 particles, got 2",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"coplanar\"\nparticles = [0, 1, 2, 1]\n"),
        "constraint[0].particles[3]",
        "particle 1 is listed twice",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = \"c\"\nb = 2\n"),
        "constraint[0].b",
        "is the same particle (2) as a",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"volume\"\nparticles = [0, 1, 2]\n"),
        "constraint[0].particles",
        "needs at least 4 particles",
    );
    assert_error(
        &with_particles(
            "[[particle]]\nposition = [5, 5, 5]\nmass = 1\n[[constraint]]\nkind = \"volume\"\nparticles = [0, 1, 2, 3]\ntetrahedra = [[0, 1, 2, 4]]\n",
        ),
        "constraint[0].tetrahedra[0][3]",
        "particle 4 is not in this constraint's `particles`",
    );
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"volume\"\nparticles = [0, 1, 2, 3]\nvolume = -1\n",
        ),
        "constraint[0].volume",
        "must be a positive number",
    );
    // Wound inwards: the mesh's volume is negative.
    assert_error(
        &with_particles(
            "[[constraint]]\nkind = \"volume\"\nparticles = [0, 1, 2, 3]\ntriangles = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]\n",
        ),
        "constraint[0].triangles",
        "must be positive",
    );
    assert_error(
        &with_particles("[[constraint]]\nkind = \"distance\"\na = 0\nb = 1\nlength = -1\n"),
        "constraint[0].length",
        "must be between 0 and 1e9",
    );
}

#[test]
fn duplicate_names_are_named() {
    assert_error(
        "[[particle]]\nname = \"x\"\nposition = [0, 0, 0]\nmass = 1\n[[particle]]\nname = \"x\"\nposition = [1, 0, 0]\nmass = 1\n",
        "particle[1].name",
        "duplicate particle name \"x\" (already particle[0])",
    );
    assert_error(
        "[[particle]]\nname = \"\"\nposition = [0, 0, 0]\nmass = 1\n",
        "particle[0].name",
        "must not be empty",
    );
}

#[test]
fn syntax_errors_give_line_and_column() {
    assert_error(
        "[world]\ndt = 0.1\ngravity = [0, -9.81\n",
        "line 3",
        "TOML syntax error",
    );
    let message = error_of("[world]\ndt == 1\n");
    assert!(message.contains("line 2, column"), "{message}");
}

#[test]
fn type_errors_give_field_and_line() {
    let message = error_of("[world]\n\ndt = \"fast\"\n");
    assert!(message.contains("world.dt (line 3, column 6)"), "{message}");
    assert!(
        message.contains("invalid type: string \"fast\""),
        "{message}"
    );
    assert_error(
        "[[particle]]\nposition = [0, 0]\nmass = 1\n",
        "particle[0].position",
        "invalid length 2",
    );
}

// ---- no input panics ----

mod never_panics {
    use proptest::prelude::*;

    use super::super::{Scene, library};

    /// Parses and builds, discarding the outcome: only a panic fails.
    fn parse_and_build(text: &str) {
        if let Ok(scene) = Scene::from_str(text, "fuzz") {
            let _ = scene.build();
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn on_arbitrary_text(text in "\\PC{0,200}") {
            parse_and_build(&text);
        }

        #[test]
        fn on_a_cut_or_edited_builtin(cut in 0usize..6000, at in 0usize..6000, insert in "[ =\\[\\]\"0-9a-z.,\n-]{0,8}") {
            let text = library::builtin("mixed").expect("mixed exists");
            let mut end = cut.min(text.len());
            while !text.is_char_boundary(end) {
                end -= 1;
            }
            let mut edited = text[..end].to_owned();
            let mut at = at.min(edited.len());
            while !edited.is_char_boundary(at) {
                at -= 1;
            }
            edited.insert_str(at, &insert);
            parse_and_build(&edited);
        }
    }
}

#[test]
fn the_interest_radius_is_read_and_a_bad_one_named() {
    let scene = Scene::from_str("[network]\ninterest_radius = 12.5\n", "test.toml")
        .expect("a radius parses");
    assert_eq!(scene.interest_radius(), Some(12.5));
    let none = Scene::from_str("", "test.toml").expect("an empty scene parses");
    assert_eq!(none.interest_radius(), None);
    assert_error(
        "[network]\ninterest_radius = -1.0\n",
        "network.interest_radius",
        "-1 must be a non-negative number of metres",
    );
    assert_error(
        "[network]\nradius = 3.0\n",
        "network.radius",
        "unknown field `radius`",
    );
}
