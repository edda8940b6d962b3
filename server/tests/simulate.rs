//! `quiver-server simulate`, run as a real process on real files.

use std::path::Path;
use std::process::{Command, Output};

use quiver_scene::library;
use quiver_tests::{Row, read_csv, scratch_dir};

const HEADER: &str = "step,time,particle,x,y,z";

fn simulate(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quiver-server"))
        .arg("simulate")
        .args(args)
        .output()
        .expect("quiver-server runs")
}

/// Runs `simulate` and expects success; returns stdout.
fn simulate_ok(args: &[&str]) -> String {
    let output = simulate(args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "failed: {args:?}\n{stderr}");
    String::from_utf8(output.stdout).expect("stdout is UTF-8")
}

fn path_str(path: &Path) -> &str {
    path.to_str().expect("scratch paths are UTF-8")
}

/// The sampled steps, in order, checking that each has one row per particle.
fn sampled_steps(rows: &[Row], particles: usize) -> Vec<u64> {
    let steps: Vec<u64> = rows.chunks(particles).map(|c| c[0].step).collect();
    for chunk in rows.chunks(particles) {
        let ids: Vec<usize> = chunk.iter().map(|r| r.particle).collect();
        assert_eq!(ids, (0..particles).collect::<Vec<_>>());
        assert!(chunk.iter().all(|r| r.step == chunk[0].step));
    }
    steps
}

#[test]
fn pendulum_writes_the_header_and_every_step() {
    let dir = scratch_dir("pendulum");
    let out = dir.join("pendulum.csv");
    let stdout = simulate_ok(&["pendulum", "--steps", "120", "--out", path_str(&out)]);
    let (header, rows) = read_csv(&out);
    assert_eq!(header, HEADER);
    let particles = 2;
    assert_eq!(rows.len(), (120 + 1) * particles);
    assert_eq!(
        sampled_steps(&rows, particles),
        (0..=120).collect::<Vec<_>>()
    );
    // Step 0 is the initial state: the bob at rest 20 degrees out.
    assert_eq!(rows[0].position, [0.0, 2.0, 0.0]);
    assert_eq!(rows[1].time, 0.0);
    assert!((rows[1].position[0] - 20f64.to_radians().sin()).abs() < 1e-12);
    let last = rows[rows.len() - 1];
    assert!((last.time - 2.0).abs() < 1e-9, "time {}", last.time);
    // The rod keeps its length.
    let [x, y, z] = last.position;
    let length = (x * x + (y - 2.0) * (y - 2.0) + z * z).sqrt();
    assert!((length - 1.0).abs() < 1e-6, "rod length {length}");
    for line in [
        "steps: 120",
        "simulated time: 2.000000 s",
        "steps/s:",
        "max violation at end:",
        "largest step max_violation:",
    ] {
        assert!(stdout.contains(line), "no `{line}` in:\n{stdout}");
    }
}

#[test]
fn every_samples_each_kth_step() {
    let dir = scratch_dir("every");
    let out = dir.join("every.csv");
    simulate_ok(&[
        "hanging-chain",
        "--steps",
        "120",
        "--every",
        "10",
        "--out",
        path_str(&out),
    ]);
    let (header, rows) = read_csv(&out);
    assert_eq!(header, HEADER);
    let particles = 21;
    assert_eq!(rows.len(), 13 * particles);
    assert_eq!(
        sampled_steps(&rows, particles),
        (0..=120).step_by(10).collect::<Vec<_>>()
    );
}

/// The bob's mean velocity over the step that ends at `step`.
fn velocity_into(rows: &[Row], step: usize) -> [f64; 3] {
    let (a, b) = (rows[2 * (step - 1) + 1], rows[2 * step + 1]);
    assert_eq!((a.step, b.step), (step as u64 - 1, step as u64));
    let dt = b.time - a.time;
    std::array::from_fn(|i| (b.position[i] - a.position[i]) / dt)
}

#[test]
fn a_dt_change_keeps_the_velocity_continuous() {
    // The bob passes the bottom near step 30 at 60 Hz, at about 1.09 m/s; the
    // step doubles there. Without the engine's history correction the position
    // change per step would stay the same, and the implied velocity would halve.
    let dir = scratch_dir("schedule");
    let out = dir.join("schedule.csv");
    simulate_ok(&[
        "pendulum",
        "--steps",
        "60",
        "--dt-schedule",
        "0:0.016666666666666666,30:0.03333333333333333",
        "--out",
        path_str(&out),
    ]);
    let (_, rows) = read_csv(&out);
    assert_eq!(rows.len(), 61 * 2);
    let step_time = |s: usize| rows[2 * s + 1].time - rows[2 * s - 1].time;
    assert!((step_time(30) - 1.0 / 60.0).abs() < 1e-12);
    assert!((step_time(31) - 1.0 / 30.0).abs() < 1e-12);

    let before = velocity_into(&rows, 30);
    let after = velocity_into(&rows, 31);
    let speed = before.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(speed > 0.9, "the bob should be fast here, got {speed} m/s");
    let jump = before
        .iter()
        .zip(&after)
        .map(|(b, a)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    // Near the bottom the acceleration is centripetal, v²/L ≈ 1.2 m/s², so the
    // two mean velocities differ by about 1.2 (dt1 + dt2) / 2 ≈ 0.03 m/s; a
    // lost history correction would make it about 0.5 m/s.
    assert!(
        jump < 0.1,
        "velocity jumps by {jump} m/s across the dt change: {before:?} -> {after:?}"
    );
}

#[test]
fn a_bad_scene_file_fails_naming_the_file_and_field() {
    let dir = scratch_dir("bad-scene");
    let scene = dir.join("bad.toml");
    std::fs::write(
        &scene,
        "[[particle]]\nname = \"a\"\nposition = [0, 0, 0]\nmass = 1\n\n\
         [[constraint]]\nkind = \"distance\"\na = \"a\"\nb = \"foo\"\n",
    )
    .expect("write the scene");
    let out = dir.join("bad.csv");
    let output = simulate(&[path_str(&scene), "--steps", "10", "--out", path_str(&out)]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    for part in [
        path_str(&scene),
        "constraint[0].b",
        "unknown particle name \"foo\"",
    ] {
        assert!(stderr.contains(part), "no `{part}` in:\n{stderr}");
    }
    assert!(!out.exists(), "no CSV is written for a bad scene");

    std::fs::write(&scene, "[world]\ndt = -0.5\n").expect("write the scene");
    let output = simulate(&[path_str(&scene), "--steps", "10", "--out", path_str(&out)]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("world.dt"), "{stderr}");
    assert!(stderr.contains("out of range"), "{stderr}");
}

#[test]
fn an_unknown_scene_lists_the_builtin_names() {
    let dir = scratch_dir("unknown");
    let out = dir.join("x.csv");
    let output = simulate(&["no-such-scene", "--steps", "1", "--out", path_str(&out)]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no-such-scene"), "{stderr}");
    for name in library::names() {
        assert!(stderr.contains(name), "no `{name}` in:\n{stderr}");
    }
}

#[test]
fn bad_flags_fail_naming_the_flag() {
    let dir = scratch_dir("bad-flags");
    let out = dir.join("x.csv");
    let out = path_str(&out);
    let cases: &[(&[&str], &str)] = &[
        (&["--dt", "0"], "--dt"),
        (&["--substeps", "0"], "--substeps"),
        (&["--solver", "newton"], "newton"),
        (&["--every", "0"], "--every"),
        (&["--dt-schedule", "10:0.01,5:0.02"], "step 5 must be after"),
        (&["--dt-schedule", "0:nan"], "must be finite"),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["pendulum", "--steps", "5", "--out", out];
        args.extend_from_slice(flags);
        let output = simulate(&args);
        assert!(!output.status.success(), "{flags:?} should fail");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains(expected),
            "{flags:?}: no `{expected}` in:\n{stderr}"
        );
    }
}
