//! Limits from what runs: the real binary measures its world's step before
//! it listens. A step longer than a tick is refused by default, started at
//! the rate it holds with `--slow-world lower-rate`, and run behind with
//! `--slow-world as-asked`, where the operator's commands and `/healthz` are
//! still answered within a second. The world is `cubes-901` asked to tick at
//! 1000 Hz (a millisecond a step, which its 901 tumbling cubes never make).

mod support;

use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_tests::scratch_dir;
use support::{ServerProcess, WAIT, line_containing, line_starting, run_server};

const SLOW: &[&str] = &["--scene", "cubes-901", "--tick-hz", "1000"];

/// The target: an answer within a second, however slow the world.
const ANSWER_WITHIN: Duration = Duration::from_secs(1);

#[test]
fn a_world_whose_step_is_longer_than_a_tick_is_refused_before_listening() -> anyhow::Result<()> {
    let dir = scratch_dir("slow-world-refused");
    let data = dir.join("data");
    let data = data.to_str().context("a UTF-8 path")?;
    let mut args = vec!["--bind", "127.0.0.1:0", "--data-dir", data];
    args.extend_from_slice(SLOW);
    let (status, stdout, stderr) = run_server(&args)?;
    assert!(!status.success(), "{stdout}");
    assert!(!stdout.contains("listening:"), "{stdout}");
    assert!(
        stderr.contains("the world's step takes") && stderr.contains("at 1000 Hz (1.0 ms)"),
        "{stderr}"
    );
    assert!(stderr.contains("--slow-world"), "{stderr}");
    Ok(())
}

#[test]
fn lower_rate_starts_the_world_at_the_rate_it_holds_with_a_warning() -> anyhow::Result<()> {
    let dir = scratch_dir("slow-world-lowered");
    let mut args = SLOW.to_vec();
    args.extend_from_slice(&["--slow-world", "lower-rate"]);
    let mut server = ServerProcess::start(&dir.join("data"), &args)?;
    let warning = line_containing(&server.stderr, "(--slow-world lower-rate)", WAIT)?;
    assert!(warning.contains("WARN"), "{warning}");
    server.command("status")?;
    let status = line_starting(&server.stdout, "status:", WAIT)?;
    let hz: u32 = status
        .split(" at ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .context("the rate in the status")?
        .parse()?;
    assert!((1..1000).contains(&hz), "{status}");
    assert!(
        warning.contains(&format!("running at {hz} Hz")),
        "{warning}"
    );
    server.command("quit")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

#[test]
fn a_world_run_behind_its_tick_still_answers_within_a_second() -> anyhow::Result<()> {
    let dir = scratch_dir("slow-world-behind");
    let mut args = SLOW.to_vec();
    args.extend_from_slice(&["--slow-world", "as-asked", "--http", "127.0.0.1:0"]);
    let mut server = ServerProcess::start(&dir.join("data"), &args)?;
    line_containing(&server.stderr, "(--slow-world as-asked)", WAIT)?;
    let health = format!(
        "http://{}/healthz",
        line_starting(&server.stdout, "http:", WAIT)?
    );
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(5)))
        .build()
        .into();
    let mut slowest = Duration::ZERO;
    let began = Instant::now();
    let mut ticks = Vec::new();
    for _ in 0..5 {
        std::thread::sleep(Duration::from_millis(300));
        let asked = Instant::now();
        server.command("status")?;
        let status = line_starting(&server.stdout, "status:", WAIT)?;
        slowest = slowest.max(asked.elapsed());
        // The rate starts as asked; the adaptive tick rate may then lower it
        // a quarter per slow window, which leaves the world behind all the same.
        assert!(status.contains(" Hz, "), "{status}");
        ticks.push(tick_of(&status)?);
        let asked = Instant::now();
        let code = agent.get(&health).call()?.status().as_u16();
        slowest = slowest.max(asked.elapsed());
        assert_eq!(code, 200, "the tick loop advanced within the last second");
    }
    println!("slowest answer to status or /healthz: {slowest:?}");
    assert!(slowest < ANSWER_WITHIN, "{slowest:?}");
    // Behind indeed: far fewer steps than 1000 a second.
    let stepped = ticks.last().copied().unwrap_or(0) - ticks.first().copied().unwrap_or(0);
    let asked = 1000.0 * began.elapsed().as_secs_f64();
    assert!(
        (stepped as f64) < asked / 2.0,
        "{ticks:?} in {:?}",
        began.elapsed()
    );
    server.command("quit")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

/// The tick in a `status:` line (its prefix taken off).
fn tick_of(status: &str) -> anyhow::Result<u64> {
    let tick = status
        .strip_prefix("tick ")
        .and_then(|rest| rest.split(' ').next())
        .with_context(|| format!("no tick in `{status}`"))?;
    Ok(tick.parse()?)
}
