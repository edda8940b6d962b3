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
    assert_eq!(row.error, 0.0);
    assert_eq!(row.rms_error, 0.0);
    assert_eq!(row.max_error, 0.0);
    assert_eq!(row.energy_drift_vs_reference, 0.0);
    // Its error is below the reference's own: it cannot be told from it.
    assert!(r.check.own_error > 0.0, "{:?}", r.check);
    assert!(row.unresolved);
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
        // (within 10%), at the end and over the horizon alike.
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
        assert!(
            more.error <= fewer.error * 1.1,
            "horizon error {} -> {} at {}",
            fewer.error,
            more.error,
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

/// A scene file of the test's own in a scratch directory (deleted with it).
fn scene_file(name: &str, text: &str) -> (quiver_tests::ScratchDir, String) {
    let dir = scratch_dir(&format!("tradeoff-{name}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("scene written");
    let path = path.to_str().expect("UTF-8 path").to_owned();
    (dir, path)
}

/// A 1 kg bob on a 1 m rod released at 60°, no damping.
const PENDULUM_60: &str = "[world]\nname = \"pendulum-60\"\ndamping = 0.0\n\
[[particle]]\nname = \"pivot\"\nposition = [0.0, 2.0, 0.0]\nmass = 0.0\n\
[[particle]]\nname = \"bob\"\nposition = [0.8660254037844386, 1.5, 0.0]\nmass = 1.0\n\
[[constraint]]\nkind = \"distance\"\na = \"pivot\"\nb = \"bob\"\nlength = 1.0\n";

#[test]
fn a_pendulums_end_error_wraps_but_its_horizon_error_falls_with_the_rate() {
    let (_dir, path) = scene_file("pendulum-60", PENDULUM_60);
    let r = report(&[
        &path,
        "--seconds=12",
        "--dt=30hz,60hz,120hz,240hz",
        "--substeps=1",
        "--iterations=20",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=1920hz",
    ]);
    // No chaos: the nudge never reaches the threshold, the horizon is the run.
    let h = r.check.horizon;
    assert!(!h.reached, "{h:?}");
    assert!((h.time - 12.0).abs() < 1e-9, "{h:?}");
    let end: Vec<f64> = r.rows.iter().map(|row| row.rms_error).collect();
    let averaged: Vec<f64> = r.rows.iter().map(|row| row.error).collect();
    println!("end {end:?}\nhorizon {averaged:?}");
    // The end error is a phase that wraps: it does not fall with the rate.
    assert!(end.windows(2).any(|p| p[1] > p[0]), "{end:?}");
    // Averaged over the horizon it falls at every doubling.
    assert!(averaged.windows(2).all(|p| p[1] < p[0]), "{averaged:?}");
    // The more accurate rates lose less of the swing too.
    let swing: Vec<f64> = r.rows.iter().map(|row| row.retention.swing).collect();
    assert!(swing.windows(2).all(|p| p[1] > p[0]), "{swing:?}");
}

#[test]
fn rope_bridge_grows_a_nudge_and_its_reference_does_not_resolve_fine_settings() {
    let r = report(&[
        "rope-bridge",
        "--seconds=8",
        "--dt=60hz,240hz",
        "--substeps=1,4",
        "--iterations=20",
        "--solver=gs",
        "--runs=1",
        "--reference-dt=480hz",
        "--reference-iterations=40",
        "--target-stretch=50%",
    ]);
    let h = r.check.horizon;
    let tau = h.e_folding.expect("the bridge amplifies a nudge");
    println!("{h:?} own error {:.3e}", r.check.own_error);
    assert!(tau > 0.1 && tau < 5.0, "e-folding {tau} s");
    for row in &r.rows {
        println!(
            "{} error {:.3e} unresolved {}",
            row.setting, row.error, row.unresolved
        );
        assert_eq!(
            row.unresolved,
            row.error <= r.check.own_error,
            "{}",
            row.setting
        );
    }
    // Finer settings come closer to the 480 Hz reference than the 240 Hz
    // reference does: unresolved, and never named though they meet the target.
    assert!(r.rows[1..].iter().any(|row| row.unresolved), "{:?}", r.rows);
    let coarse = &r.rows[0];
    assert!(!coarse.unresolved, "{coarse:?}");
    let chosen = r.chosen.map(|i| &r.rows[i]);
    assert!(chosen.is_none_or(|c| !c.unresolved), "{chosen:?}");
    let mut text = Vec::new();
    r.write_text(&mut text).expect("text");
    let text = String::from_utf8(text).expect("UTF-8");
    assert!(text.contains("e-folding time"), "{text}");
    assert!(text.contains("unresolved"), "{text}");
}

#[test]
fn energy_above_the_limit_is_flagged_as_a_gain() {
    // A particle thrown upwards trades kinetic for potential energy, its total
    // constant; a limit just under its energy is crossed at once, one well
    // above it never.
    let text = "[world]\ndt = 0.016666666666666666\n[[particle]]\nposition = [0.0, 1.0, 0.0]\nvelocity = [0.0, 5.0, 0.0]\nmass = 1.0\n";
    let scene = quiver_scene::Scene::from_str(text, "throw").expect("valid scene");
    let run = |margin: f64| {
        let mut world = scene.build().expect("builds");
        let start = tradeoff::metrics::midpoint_energy(&world).total();
        let limits = tradeoff::measure::Limits {
            max_energy: start + margin,
            bounds: tradeoff::metrics::Bounds {
                min: quiver_physics::DVec3::splat(-1e3),
                max: quiver_physics::DVec3::splat(1e3),
            },
        };
        tradeoff::measure::accuracy_run(&mut world, 60, Some(&limits), 0.1)
    };
    let (kind, at) = run(-1e-6).unstable.expect("flagged");
    assert_eq!(kind, tradeoff::measure::Instability::EnergyGain);
    assert!(at < 0.02, "{at}");
    let fine = run(1e-6);
    assert_eq!(fine.unstable, None, "{fine:?}");
    assert_eq!(fine.samples.len(), 11);
}

/// A double pendulum of two 1 kg bobs on 1 m rods, released horizontal, no
/// damping, with the Jacobi relaxation factor `{relaxation}`.
fn double_pendulum(relaxation: f64) -> String {
    format!(
        "[world]\nname = \"double-pendulum\"\ndamping = 0.0\nrelaxation = {relaxation:?}\n\
         [[particle]]\nname = \"pivot\"\nposition = [0.0, 2.0, 0.0]\nmass = 0.0\n\
         [[particle]]\nname = \"a\"\nposition = [1.0, 2.0, 0.0]\nmass = 1.0\n\
         [[particle]]\nname = \"b\"\nposition = [2.0, 2.0, 0.0]\nmass = 1.0\n\
         [[constraint]]\nkind = \"distance\"\na = \"pivot\"\nb = \"a\"\nlength = 1.0\n\
         [[constraint]]\nkind = \"distance\"\na = \"a\"\nb = \"b\"\nlength = 1.0\n"
    )
}

#[test]
fn over_relaxed_jacobi_gains_energy_on_a_passive_pendulum_and_is_flagged() {
    // Relaxation 2 reflects each rod's violation instead of removing it: with
    // one iteration nothing damps the reflection and the swing gains energy;
    // more iterations and Gauss-Seidel stay passive, as does relaxation 1.
    let flags = |path: &str| {
        report(&[
            path,
            "--seconds=2",
            "--dt=30hz,60hz",
            "--substeps=1",
            "--iterations=1,4",
            "--solver=gs,jacobi",
            "--runs=1",
            "--reference-dt=960hz",
        ])
    };
    let (_dir, path) = scene_file("double-pendulum-2", &double_pendulum(2.0));
    let r = flags(&path);
    for row in &r.rows {
        let gains =
            row.setting.solver == quiver_physics::SolverKind::Jacobi && row.setting.iterations == 1;
        match row.unstable {
            Some((kind, at)) => {
                assert!(gains, "{} flagged {kind} at {at} s", row.setting);
                assert_eq!(kind, tradeoff::measure::Instability::EnergyGain);
                assert!(at < 1.0, "{}: {at} s", row.setting);
            }
            None => assert!(!gains, "{} not flagged", row.setting),
        }
    }
    let mut text = Vec::new();
    r.write_text(&mut text).expect("text");
    let text = String::from_utf8(text).expect("UTF-8");
    assert!(text.contains("UNSTABLE energy-gain"), "{text}");
    let (_dir, path) = scene_file("double-pendulum-1", &double_pendulum(1.0));
    let r = flags(&path);
    assert!(r.rows.iter().all(|row| row.is_stable()), "{:?}", r.rows);
}

#[test]
fn spin_and_swing_retention_rise_with_substeps() {
    let (_dir, path) = scene_file("pendulum-spin", PENDULUM_60);
    let r = report(&[
        &path,
        "--seconds=0.1",
        "--dt=60hz",
        "--substeps=1,2,4,8",
        "--iterations=4",
        "--solver=gs",
        "--runs=1",
    ]);
    let spin: Vec<f64> = r.rows.iter().map(|row| row.retention.spin).collect();
    let swing: Vec<f64> = r.rows.iter().map(|row| row.retention.swing).collect();
    println!("spin {spin:?}\nswing {swing:?}");
    assert!(spin.windows(2).all(|p| p[1] > p[0]), "{spin:?}");
    assert!(swing.windows(2).all(|p| p[1] > p[0]), "{swing:?}");
    // The fit of docs/TRADEOFF.md: 1 / sqrt(1 + 1.8 h w^2 t), w one turn a
    // second, t = 5 s (the scene has no damping).
    for (row, kept) in r.rows.iter().zip(&spin) {
        let h = row.setting.substep_dt();
        let w = std::f64::consts::TAU;
        let fit = 1.0 / (1.0 + 1.8 * h * w * w * 5.0).sqrt();
        assert!(
            (kept - fit).abs() < 0.03,
            "{}: {kept} against {fit}",
            row.setting
        );
    }
}
