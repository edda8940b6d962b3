//! `--state-file` on the real binary: a server killed with SIGKILL after a
//! save resumes from that save exactly (every position and previous position,
//! the tick, the tick rate), keeps going, saves again on SIGTERM; a state file
//! from another scene is refused with a clear error; so is a damaged one
//! (every flipped byte), naming the previous save it keeps, which resumes;
//! a second server on the same file and a file in a missing directory are
//! refused at start.

mod support;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use quiver_tests::{ScratchDir, scratch_dir};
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

/// A scratch directory holding [`MOVING_SCENE`], the path of its state file
/// and a data directory: what every test here starts servers on.
struct Stage {
    dir: ScratchDir,
    scene: String,
    state: String,
    data: PathBuf,
}

impl Stage {
    fn new(name: &str) -> anyhow::Result<Self> {
        let dir = scratch_dir(name);
        let scene = dir.join("moving.toml");
        std::fs::write(&scene, MOVING_SCENE)?;
        let scene = utf8(scene)?;
        let state = utf8(dir.join("world.state"))?;
        let data = dir.join("data");
        Ok(Self {
            dir,
            scene,
            state,
            data,
        })
    }

    /// A server on the scene and the state file, with `extra` flags.
    fn start(&self, extra: &[&str]) -> anyhow::Result<ServerProcess> {
        let mut args = vec!["--scene", &self.scene, "--state-file", &self.state];
        args.extend_from_slice(extra);
        ServerProcess::start(&self.data, &args)
    }
}

fn utf8(path: PathBuf) -> anyhow::Result<String> {
    path.into_os_string()
        .into_string()
        .map_err(|p| anyhow::anyhow!("not a UTF-8 path: {p:?}"))
}

/// SIGTERM, which saves on the way out; the server must exit 0.
fn stop(server: &mut ServerProcess) -> anyhow::Result<()> {
    server.signal("TERM")?;
    let status = server.wait_exit(Duration::from_secs(10))?;
    anyhow::ensure!(status.success(), "exit status {status}");
    Ok(())
}

/// `quiver-server` on a free port with `data` and `args` until it exits (it
/// must refuse to start): its stderr.
fn refused(data: &str, args: &[&str]) -> anyhow::Result<String> {
    let mut all = vec!["--bind", "127.0.0.1:0", "--data-dir", data];
    all.extend_from_slice(args);
    let (status, _, stderr) = run_server(&all)?;
    anyhow::ensure!(!status.success(), "it started: {stderr}");
    Ok(stderr)
}

#[test]
fn a_server_killed_after_a_save_resumes_that_world_exactly() -> anyhow::Result<()> {
    let stage = Stage::new("state-file-resume")?;
    let state = &stage.state;

    let mut first = stage.start(&["--save-every", "1"])?;
    // A tick rate that is not the default, to see that it survives too.
    first.command("tick-rate 50")?;
    line_starting(&first.stdout, "ok: tick rate 50", WAIT)?;
    // Two saves after the change, then no warning: SIGKILL.
    line_containing(&first.stderr, "state saved", WAIT)?;
    line_containing(&first.stderr, "state saved", WAIT)?;
    first.child.kill()?;
    first.child.wait()?;

    let saved = dump(state)?;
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

    let mut second = stage.start(&["--save-every", "1"])?;
    let resumed = line_starting(&second.stdout, "resumed:", WAIT)?;
    assert_eq!(
        resumed,
        format!("tick {tick} state-sha256 {digest}"),
        "the live world right after resuming is the saved one, bit for bit"
    );
    // It goes on from there, at the saved rate, and saves on SIGTERM.
    std::thread::sleep(Duration::from_millis(300));
    stop(&mut second)?;
    let after = dump(state)?;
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
    let stage = Stage::new("state-file-mismatch")?;
    let state = &stage.state;
    stop(&mut stage.start(&[])?)?;
    assert!(std::path::Path::new(state).exists(), "saved on SIGTERM");

    let data = stage.data.to_str().context("UTF-8 path")?;
    // The default scene, not the one the file was saved from.
    let stderr = refused(data, &["--state-file", state])?;
    assert!(
        stderr.contains("cannot resume from") && stderr.contains("saved from another scene"),
        "{stderr}"
    );

    std::fs::write(state, b"QUIVSTAT garbage")?;
    let stderr = refused(data, &["--scene", &stage.scene, "--state-file", state])?;
    assert!(stderr.contains("is not a Quiver state file"), "{stderr}");
    Ok(())
}

#[test]
fn a_damaged_state_file_is_refused_by_name_and_the_previous_save_resumes() -> anyhow::Result<()> {
    let stage = Stage::new("state-file-damaged")?;
    let state = &stage.state;
    let mut server = stage.start(&["--save-every", "1"])?;
    line_containing(&server.stderr, "state saved", WAIT)?;
    stop(&mut server)?;
    let previous = format!("{state}.prev");
    let kept = dump(&previous)?;
    let good = std::fs::read(state)?;

    // 48 single-byte flips spread over the whole file, each a start refused.
    let data = stage.data.to_str().context("UTF-8 path")?;
    for i in 0..48 {
        let at = i * (good.len() - 1) / 47;
        let mut damaged = good.clone();
        damaged[at] ^= 0x5a;
        std::fs::write(state, &damaged)?;
        let stderr = refused(data, &["--scene", &stage.scene, "--state-file", state])?;
        assert!(
            stderr.contains(state.as_str())
                && (stderr.contains("checksum does not match")
                    || stderr.contains("is not a Quiver state file")),
            "byte {at}: {stderr}"
        );
        assert!(stderr.contains(&previous), "names the kept save: {stderr}");
    }

    // The kept generation resumes, exactly as saved.
    std::fs::copy(&previous, state)?;
    let mut server = stage.start(&["--save-every", "1"])?;
    let resumed = line_starting(&server.stdout, "resumed:", WAIT)?;
    let want = format!(
        "tick {} state-sha256 {}",
        field(&kept, "tick")?,
        field(&kept, "state-sha256")?
    );
    assert_eq!(resumed, want);
    stop(&mut server)?;
    Ok(())
}

#[test]
fn a_second_server_on_the_same_state_file_refuses_to_start() -> anyhow::Result<()> {
    let stage = Stage::new("state-file-locked")?;
    let state = &stage.state;
    let mut first = stage.start(&[])?;
    let other = utf8(stage.dir.join("other"))?;
    let stderr = refused(&other, &["--scene", &stage.scene, "--state-file", state])?;
    assert!(
        stderr.contains("in use by another server") && stderr.contains(state.as_str()),
        "{stderr}"
    );
    // The first one is unharmed and still saves.
    stop(&mut first)?;
    line_containing(&first.stderr, "state saved", WAIT)?;

    let missing = utf8(stage.dir.join("no-such-dir").join("world.state"))?;
    let stderr = refused(&other, &["--scene", &stage.scene, "--state-file", &missing])?;
    assert!(
        stderr.contains("no-such-dir") && stderr.contains("does not exist"),
        "{stderr}"
    );
    Ok(())
}
