//! `--state-file` on the real binary: a server killed with SIGKILL after a
//! save resumes from that save exactly (every position and previous position,
//! the tick, the tick rate), keeps going, saves again on SIGTERM; a state file
//! from another scene is refused with a clear error; so is a damaged one
//! (every flipped byte), naming the previous save it keeps, which resumes;
//! a second server on the same file and a file in a missing directory are
//! refused at start.

mod support;

use std::time::Duration;

use anyhow::Context;
use quiver_tests::scratch_dir;
use support::{ServerProcess, WAIT, line_containing, line_starting, run_server};

/// Things in motion: a pendulum rope swinging and a ball rolling, so that a
/// lost velocity would show.
const MOVING_SCENE: &str = r#"
[world]
name = "moving"
gravity = [0.0, -9.81, 0.0]

[[particle]]
name = "pivot"
position = [0.0, 5.0, 0.0]
mass = 0.0

[[particle]]
name = "bob"
position = [2.0, 5.0, 0.0]
mass = 1.0
velocity = [0.0, 0.0, 1.5]

[[particle]]
name = "ball"
position = [-3.0, 0.5, 0.0]
mass = 2.0
velocity = [0.7, 4.0, 0.2]

[[constraint]]
kind = "distance"
a = "pivot"
b = "bob"

[[constraint]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;

/// `state-dump` of `path`: the value after `key: `, and the whole text.
fn dump(path: &str) -> anyhow::Result<String> {
    let (status, stdout, stderr) = run_server(&["state-dump", path])?;
    anyhow::ensure!(status.success(), "state-dump failed: {stderr}");
    Ok(stdout)
}

fn field<'a>(dump: &'a str, key: &str) -> anyhow::Result<&'a str> {
    dump.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(": ")))
        .with_context(|| format!("no `{key}` in the dump"))
}

#[test]
fn a_server_killed_after_a_save_resumes_that_world_exactly() -> anyhow::Result<()> {
    let dir = scratch_dir("state-file-resume");
    let scene = dir.join("moving.toml");
    std::fs::write(&scene, MOVING_SCENE)?;
    let scene = scene.to_str().context("UTF-8 path")?.to_string();
    let state = dir.join("world.state");
    let state = state.to_str().context("UTF-8 path")?.to_string();
    let data = dir.join("data");
    let args = [
        "--scene",
        &scene,
        "--state-file",
        &state,
        "--save-every",
        "1",
    ];

    let mut first = ServerProcess::start(&data, &args)?;
    // A tick rate that is not the default, to see that it survives too.
    first.command("tick-rate 50")?;
    line_starting(&first.stdout, "ok: tick rate 50", WAIT)?;
    // Two saves after the change, then no warning: SIGKILL.
    line_containing(&first.stderr, "state saved", WAIT)?;
    line_containing(&first.stderr, "state saved", WAIT)?;
    first.child.kill()?;
    first.child.wait()?;

    let saved = dump(&state)?;
    let tick: u64 = field(&saved, "tick")?.parse()?;
    assert!(tick >= 50, "saved at tick {tick}");
    assert_eq!(field(&saved, "tick-hz")?, "50");
    assert_eq!(field(&saved, "particles")?, "3");
    let digest = field(&saved, "state-sha256")?.to_string();
    // The bob and the ball are moving: their previous positions differ.
    for row in saved
        .lines()
        .filter(|l| l.starts_with("1 ") || l.starts_with("2 "))
    {
        let v: Vec<&str> = row.split(' ').collect();
        assert_ne!(v[1..4], v[4..7], "particle in motion: {row}");
    }

    let mut second = ServerProcess::start(&data, &args)?;
    let resumed = line_starting(&second.stdout, "resumed:", WAIT)?;
    assert_eq!(
        resumed,
        format!("tick {tick} state-sha256 {digest}"),
        "the live world right after resuming is the saved one, bit for bit"
    );
    // It goes on from there, at the saved rate, and saves on SIGTERM.
    std::thread::sleep(Duration::from_millis(300));
    second.signal("TERM")?;
    let status = second.wait_exit(Duration::from_secs(10))?;
    assert!(status.success(), "exit status {status}");
    let after = dump(&state)?;
    let later: u64 = field(&after, "tick")?.parse()?;
    assert!(
        later > tick,
        "the resumed server stepped on: {tick} -> {later}"
    );
    assert_eq!(field(&after, "tick-hz")?, "50");
    Ok(())
}

#[test]
fn a_state_file_from_another_scene_is_refused_with_a_clear_error() -> anyhow::Result<()> {
    let dir = scratch_dir("state-file-mismatch");
    let scene = dir.join("moving.toml");
    std::fs::write(&scene, MOVING_SCENE)?;
    let scene = scene.to_str().context("UTF-8 path")?.to_string();
    let state = dir.join("world.state");
    let state = state.to_str().context("UTF-8 path")?.to_string();
    let data = dir.join("data");
    let mut server = ServerProcess::start(&data, &["--scene", &scene, "--state-file", &state])?;
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    assert!(std::path::Path::new(&state).exists(), "saved on SIGTERM");

    let data = data.to_str().context("UTF-8 path")?;
    let (status, _, stderr) = run_server(&[
        "--bind",
        "127.0.0.1:0",
        "--data-dir",
        data,
        "--state-file",
        &state,
    ])?;
    assert!(!status.success());
    assert!(
        stderr.contains("cannot resume from") && stderr.contains("saved from another scene"),
        "{stderr}"
    );

    std::fs::write(&state, b"QUIVSTAT garbage")?;
    let (status, _, stderr) = run_server(&[
        "--bind",
        "127.0.0.1:0",
        "--data-dir",
        data,
        "--scene",
        &scene,
        "--state-file",
        &state,
    ])?;
    assert!(!status.success());
    assert!(stderr.contains("is not a Quiver state file"), "{stderr}");
    Ok(())
}

/// `quiver-server` started on `scene` and `state` until it exits (it must
/// refuse to start): its stderr.
fn refused(data: &str, scene: &str, state: &str) -> anyhow::Result<String> {
    let (status, _, stderr) = run_server(&[
        "--bind",
        "127.0.0.1:0",
        "--data-dir",
        data,
        "--scene",
        scene,
        "--state-file",
        state,
    ])?;
    anyhow::ensure!(!status.success(), "it started: {stderr}");
    Ok(stderr)
}

#[test]
fn a_damaged_state_file_is_refused_by_name_and_the_previous_save_resumes() -> anyhow::Result<()> {
    let dir = scratch_dir("state-file-damaged");
    let scene = dir.join("moving.toml");
    std::fs::write(&scene, MOVING_SCENE)?;
    let scene = scene.to_str().context("UTF-8 path")?.to_string();
    let state = dir.join("world.state");
    let state = state.to_str().context("UTF-8 path")?.to_string();
    let data = dir.join("data");
    let args = [
        "--scene",
        &scene,
        "--state-file",
        &state,
        "--save-every",
        "1",
    ];
    let mut server = ServerProcess::start(&data, &args)?;
    line_containing(&server.stderr, "state saved", WAIT)?;
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    let previous = format!("{state}.prev");
    let kept = dump(&previous)?;
    let good = std::fs::read(&state)?;

    // 48 single-byte flips spread over the whole file, each a start refused.
    let data = data.to_str().context("UTF-8 path")?;
    for i in 0..48 {
        let at = i * (good.len() - 1) / 47;
        let mut damaged = good.clone();
        damaged[at] ^= 0x5a;
        std::fs::write(&state, &damaged)?;
        let stderr = refused(data, &scene, &state)?;
        assert!(
            stderr.contains(&state)
                && (stderr.contains("checksum does not match")
                    || stderr.contains("is not a Quiver state file")),
            "byte {at}: {stderr}"
        );
        assert!(stderr.contains(&previous), "names the kept save: {stderr}");
    }

    // The kept generation resumes, exactly as saved.
    std::fs::copy(&previous, &state)?;
    let mut server = ServerProcess::start(&dir.join("data"), &args)?;
    let resumed = line_starting(&server.stdout, "resumed:", WAIT)?;
    let want = format!(
        "tick {} state-sha256 {}",
        field(&kept, "tick")?,
        field(&kept, "state-sha256")?
    );
    assert_eq!(resumed, want);
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

#[test]
fn a_second_server_on_the_same_state_file_refuses_to_start() -> anyhow::Result<()> {
    let dir = scratch_dir("state-file-locked");
    let scene = dir.join("moving.toml");
    std::fs::write(&scene, MOVING_SCENE)?;
    let scene = scene.to_str().context("UTF-8 path")?.to_string();
    let state = dir.join("world.state");
    let state = state.to_str().context("UTF-8 path")?.to_string();
    let mut first = ServerProcess::start(
        &dir.join("data"),
        &["--scene", &scene, "--state-file", &state],
    )?;
    let other = dir.join("other");
    let other = other.to_str().context("UTF-8 path")?;
    let stderr = refused(other, &scene, &state)?;
    assert!(
        stderr.contains("in use by another server") && stderr.contains(&state),
        "{stderr}"
    );
    // The first one is unharmed and still saves.
    first.signal("TERM")?;
    assert!(first.wait_exit(Duration::from_secs(10))?.success());
    line_containing(&first.stderr, "state saved", WAIT)?;

    let missing = dir.join("no-such-dir").join("world.state");
    let missing = missing.to_str().context("UTF-8 path")?;
    let stderr = refused(other, &scene, missing)?;
    assert!(
        stderr.contains("no-such-dir") && stderr.contains("does not exist"),
        "{stderr}"
    );
    Ok(())
}
