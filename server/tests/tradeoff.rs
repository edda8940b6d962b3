//! `quiver-server tradeoff` on small scenes, a second or two simulated: its
//! numbers are consistent with each other and with the reference.

use std::process::Command;

use clap::Parser;
use quiver_server::tools::tradeoff::{self, Report, TradeoffArgs};
use quiver_tests::scratch_dir;

/// The subcommand's flags, parsed as the binary parses them.
#[derive(Debug, Parser)]
struct Cli {
    #[command(flatten)]
    args: TradeoffArgs,
}

fn report(flags: &[&str]) -> Report {
    let cli = Cli::try_parse_from(std::iter::once("tradeoff").chain(flags.iter().copied()))
        .expect("flags parse");
    tradeoff::run(&cli.args).expect("the sweep runs")
}

#[test]
fn reference_against_itself_has_zero_error() {
    // The grid's only setting is the reference's own: 480 Hz, 1 substep, 64
    // Gauss-Seidel iterations, over the same second.
    let r = report(&[
        "hanging-chain",
        "--seconds=1",
        "--dt=480hz",
        "--substeps=1",
        "--iterations=64",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
        "--reference-iterations=64",
    ]);
    assert_eq!(r.rows.len(), 1);
    let row = &r.rows[0];
    assert!(row.is_stable());
    assert_eq!(row.steps, 480);
    assert_eq!(row.rms_error, 0.0);
    assert_eq!(row.max_error, 0.0);
    assert_eq!(row.energy_drift_vs_reference, 0.0);
    // A different setting against the same reference is not zero.
    let other = report(&[
        "hanging-chain",
        "--seconds=1",
        "--dt=480hz",
        "--substeps=1",
        "--iterations=8",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
        "--reference-iterations=64",
    ]);
    assert!(other.rows[0].rms_error > 0.0);
}

#[test]
fn rope_error_falls_or_stays_as_iterations_rise() {
    let r = report(&[
        "hanging-chain",
        "--seconds=1",
        "--dt=60hz",
        "--substeps=1",
        "--iterations=1,2,4,8,16",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
        "--reference-iterations=128",
    ]);
    let iterations: Vec<u32> = r.rows.iter().map(|row| row.setting.iterations).collect();
    assert_eq!(iterations, vec![1, 2, 4, 8, 16]);
    for pair in r.rows.windows(2) {
        let (fewer, more) = (&pair[0], &pair[1]);
        assert!(fewer.is_stable() && more.is_stable());
        // The stretch (the solver's own error) falls strictly; the distance from
        // the reference falls until the step's own error dominates, then stays
        // (within 10%).
        let (s0, s1) = (
            fewer.max_stretch.expect("a rope has rods"),
            more.max_stretch.expect("a rope has rods"),
        );
        assert!(s1 < s0, "stretch {s0} -> {s1} at {}", more.setting);
        assert!(
            more.rms_error <= fewer.rms_error * 1.1,
            "error {} -> {} at {}",
            fewer.rms_error,
            more.rms_error,
            more.setting
        );
    }
    let (first, last) = (&r.rows[0], &r.rows[4]);
    assert!(last.rms_error < first.rms_error / 2.0, "{first:?} {last:?}");
}

#[test]
fn an_unstable_setting_is_reported_unstable() {
    // One step per second: the bridge's planks and ropes are flung apart.
    let r = report(&[
        "rope-bridge",
        "--seconds=2",
        "--dt=1s,60hz",
        "--substeps=1",
        "--iterations=4",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
    ]);
    let (slow, fast) = (&r.rows[0], &r.rows[1]);
    assert_eq!(slow.setting.dt, 1.0);
    let (kind, at) = slow.unstable.expect("1 s steps are unstable");
    assert!(at <= 2.0, "{kind} at {at}");
    assert!(slow.rms_error.is_nan());
    assert!(!slow.pareto, "unstable settings are never on the front");
    assert!(fast.is_stable() && fast.pareto);
    let mut text = Vec::new();
    r.write_text(&mut text).expect("text");
    let text = String::from_utf8(text).expect("UTF-8");
    assert!(text.contains("UNSTABLE"), "{text}");
    assert!(text.contains("1 of 2 settings unstable"), "{text}");
    // The picture shows it too, as a cross at its cost.
    let svg = r.svg().expect("draws");
    assert!(
        svg.contains("unstable"),
        "the legend names unstable settings"
    );
}

#[test]
fn dt_change_correction_keeps_velocities_the_uncorrected_change_does_not() {
    let r = report(&[
        "hanging-chain",
        "--seconds=1",
        "--dt=60hz",
        "--substeps=1",
        "--iterations=8",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
        "--dt-shift=60hz:30hz",
    ]);
    let (_, rows) = r.shift.as_ref().expect("the experiment ran");
    let (exact, seed, none) = (&rows[0], &rows[1], &rows[2]);
    assert!(exact.velocity_jump < 1e-12, "{exact:?}");
    // The seed's formula: g (h' - h) / 2 = 0.082 m/s on each movable link.
    assert!(
        seed.velocity_jump > 0.05 && seed.velocity_jump < 0.082,
        "{seed:?}"
    );
    for row in [seed, none] {
        assert_eq!(exact.velocity_error_before, row.velocity_error_before);
    }
    assert!(none.velocity_jump > 0.1, "{none:?}");
    assert!(
        none.energy_jump < 0.0,
        "half the velocity: less kinetic energy"
    );
    assert!(none.velocity_error_after > exact.velocity_error_after);
}

#[test]
fn the_binary_writes_csv_and_svg_and_names_the_cheapest_setting() {
    let dir = scratch_dir("tradeoff-binary");
    let (csv, svg) = (dir.join("rope.csv"), dir.join("rope.svg"));
    let output = Command::new(env!("CARGO_BIN_EXE_quiver-server"))
        .args([
            "tradeoff",
            "hanging-chain",
            "--seconds=1",
            "--dt=30hz,60hz",
            "--substeps=1,2",
            "--iterations=2,8",
            "--solver=gs,jacobi",
            "--runs=1",
            "--reference-dt=480hz",
            "--target-error=50cm",
            "--target-stretch=20%",
        ])
        .arg("--csv")
        .arg(&csv)
        .arg("--svg")
        .arg(&svg)
        .output()
        .expect("quiver-server runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("< cheapest setting with"), "{stdout}");
    let text = std::fs::read_to_string(&csv).expect("CSV written");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(tradeoff::table::CSV_HEADER));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 16);
    let columns = tradeoff::table::CSV_HEADER.split(',').count();
    assert!(rows.iter().all(|r| r.len() == columns));
    assert!(
        rows.iter().any(|r| r[columns - 1] == "true"),
        "a front exists"
    );
    let picture = std::fs::read_to_string(&svg).expect("SVG written");
    assert!(picture.starts_with("<svg"));
    assert!(picture.contains("Pareto front"));
}

#[test]
fn bad_flags_are_refused_by_name() {
    for flags in [
        vec!["rope-bridge", "--dt=0hz"],
        vec!["rope-bridge", "--solver=newton"],
        vec!["rope-bridge", "--target-error=far"],
        vec!["rope-bridge", "--runs=0"],
    ] {
        let parsed = Cli::try_parse_from(std::iter::once("tradeoff").chain(flags.iter().copied()));
        assert!(parsed.is_err(), "{flags:?}");
    }
    let cli = Cli::try_parse_from(["tradeoff", "no-such-scene", "--seconds=1"]).expect("parses");
    let error = tradeoff::run(&cli.args).expect_err("unknown scene");
    assert!(format!("{error:#}").contains("rope-bridge"), "{error:#}");
}

#[test]
fn a_world_built_at_its_step_falls_as_a_switched_one_does() {
    // The sweep builds each setting's world with `Scene::with_stepping`; a
    // world switched with `set_dt` falls the same, except with the seed's
    // correction alone.
    let text = "[world]\ndt = 0.016666666666666666\n[[particle]]\nposition = [0.0, 100.0, 0.0]\nmass = 1.0\n";
    let h = 1.0 / 240.0;
    let fall = |text: &str| {
        let scene = quiver_scene::Scene::from_str(text, "free-fall").expect("valid scene");
        let mut built = scene
            .with_stepping(scene.settings().solver, h)
            .expect("valid step")
            .build()
            .expect("builds");
        let mut switched = scene.build().expect("builds");
        switched.set_dt(h).expect("valid step");
        for _ in 0..240 {
            built.step();
            switched.step();
        }
        let y = |w: &quiver_physics::World| w.particles().positions()[0].y;
        (y(&built), y(&switched), scene)
    };
    let exact = 100.0 - 0.5 * 9.81 * 1.0f64.powi(2);
    let (built, switched, scene) = fall(text);
    assert!((built - exact).abs() < 1e-9, "{built}");
    assert!((switched - exact).abs() < 1e-9, "{switched}");
    // The seed's formula keeps the start velocity of a 60 Hz history:
    // g (1/60 - 1/240) / 2 = 6.1 cm/s too slow downwards, 6.1 cm after 1 s.
    let (_, seed, _) = fall(&text.replace("[world]\n", "[world]\ndt_correction = \"seed\"\n"));
    let off = seed - exact;
    assert!((off - 0.5 * 9.81 * (1.0 / 60.0 - h)).abs() < 1e-6, "{off}");
    assert!(scene.with_stepping(scene.settings().solver, 0.0).is_err());
}
