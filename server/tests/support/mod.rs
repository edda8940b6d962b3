//! Shared by the process tests (`serve.rs`, `hostile.rs`, `state_file.rs`,
//! `bots.rs`): a real
//! `quiver-server` with its output read line by line, and client helpers.
//! Every wait is bounded; the process is killed when dropped.
// Each test file uses a different part of this module.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Write};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use quiver_client::core::ClientEvent;
use quiver_client::net::{CertPin, ConnectOptions, Connection};

pub const WAIT: Duration = Duration::from_secs(20);

/// A running `quiver-server` with its output read line by line.
pub struct ServerProcess {
    pub child: Child,
    stdin: Option<ChildStdin>,
    pub stdout: mpsc::Receiver<String>,
    pub stderr: mpsc::Receiver<String>,
    pub addr: SocketAddr,
    pub fingerprint: String,
    /// Where the server wrote its certificate (DER).
    pub cert_path: String,
}

fn lines(reader: impl std::io::Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(reader).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    rx
}

/// The first line from `rx` that contains `needle`, within `timeout`.
pub fn line_containing(
    rx: &mpsc::Receiver<String>,
    needle: &str,
    timeout: Duration,
) -> anyhow::Result<String> {
    let end = Instant::now() + timeout;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .with_context(|| format!("no line with `{needle}` within {timeout:?}"))?;
        if line.contains(needle) {
            return Ok(line);
        }
    }
}

/// The rest of the first line from `rx` starting with `prefix`.
pub fn line_starting(
    rx: &mpsc::Receiver<String>,
    prefix: &str,
    timeout: Duration,
) -> anyhow::Result<String> {
    let end = Instant::now() + timeout;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .with_context(|| format!("no line starting with `{prefix}` within {timeout:?}"))?;
        if let Some(rest) = line.strip_prefix(prefix) {
            return Ok(rest.trim().to_string());
        }
    }
}

impl ServerProcess {
    /// Starts `quiver-server` on 127.0.0.1 (any port) with `args`, and waits
    /// until it says where it listens.
    pub fn start(data_dir: &Path, args: &[&str]) -> anyhow::Result<Self> {
        Self::start_with_env(data_dir, args, &[])
    }

    /// [`start`](Self::start) with these environment variables set.
    pub fn start_with_env(
        data_dir: &Path,
        args: &[&str],
        env: &[(&str, &str)],
    ) -> anyhow::Result<Self> {
        let mut child = Command::new(env!("CARGO_BIN_EXE_quiver-server"))
            .args(["--bind", "127.0.0.1:0", "--data-dir"])
            .arg(data_dir)
            .args(args)
            .env("RUST_LOG", "info")
            .envs(env.iter().copied())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .context("start quiver-server")?;
        let stdin = child.stdin.take();
        let stdout = lines(child.stdout.take().context("stdout")?);
        let stderr = lines(child.stderr.take().context("stderr")?);
        let mut server = Self {
            child,
            stdin,
            stdout,
            stderr,
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            fingerprint: String::new(),
            cert_path: String::new(),
        };
        server.addr = line_starting(&server.stdout, "listening:", WAIT)?.parse()?;
        server.cert_path = line_starting(&server.stdout, "certificate:", WAIT)?;
        server.fingerprint = line_starting(&server.stdout, "cert-sha256:", WAIT)?;
        Ok(server)
    }

    pub fn command(&mut self, line: &str) -> anyhow::Result<()> {
        let stdin = self.stdin.as_mut().context("stdin is open")?;
        writeln!(stdin, "{line}")?;
        stdin.flush()?;
        Ok(())
    }

    /// Writes raw bytes to the server's standard input.
    pub fn input(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let stdin = self.stdin.as_mut().context("stdin is open")?;
        stdin.write_all(bytes)?;
        stdin.flush()?;
        Ok(())
    }

    /// The `status` line's counter `name`.
    pub fn counter(&mut self, name: &str) -> anyhow::Result<u64> {
        self.command("status")?;
        let line = line_starting(&self.stdout, "status:", WAIT)?;
        let needle = format!(" {name}=");
        let at = line
            .find(&needle)
            .with_context(|| format!("no counter {name} in `{line}`"))?;
        let digits: String = line[at + needle.len()..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        Ok(digits.parse()?)
    }

    pub fn signal(&self, name: &str) -> anyhow::Result<()> {
        let status = Command::new("kill")
            .args([&format!("-{name}"), &self.child.id().to_string()])
            .status()?;
        anyhow::ensure!(status.success(), "kill -{name} failed");
        Ok(())
    }

    pub fn wait_exit(&mut self, timeout: Duration) -> anyhow::Result<ExitStatus> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        bail!("the server did not exit within {timeout:?}")
    }

    pub fn pin(&self) -> anyhow::Result<CertPin> {
        Ok(CertPin::from_hex(&self.fingerprint)?)
    }

    /// A well-behaved client's connection (not yet welcomed).
    pub async fn connect(&self, name: &str, token: Option<String>) -> anyhow::Result<Connection> {
        let mut options = ConnectOptions::new(self.addr, self.pin()?, name);
        options.token = token;
        Ok(tokio::time::timeout(Duration::from_secs(10), Connection::connect(options)).await??)
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// `quiver-server ARGS` run to completion: its status, stdout and stderr.
pub fn run_server(args: &[&str]) -> anyhow::Result<(ExitStatus, String, String)> {
    run_server_with_env(args, &[])
}

/// [`run_server`] with these environment variables set.
pub fn run_server_with_env(
    args: &[&str],
    env: &[(&str, &str)],
) -> anyhow::Result<(ExitStatus, String, String)> {
    let output = Command::new(env!("CARGO_BIN_EXE_quiver-server"))
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .output()
        .context("run quiver-server")?;
    Ok((
        output.status,
        String::from_utf8(output.stdout)?,
        String::from_utf8(output.stderr)?,
    ))
}

/// The next event matching `want`, within `timeout`.
pub async fn event_where(
    conn: &mut Connection,
    timeout: Duration,
    mut want: impl FnMut(&ClientEvent) -> bool,
) -> anyhow::Result<ClientEvent> {
    let end = tokio::time::Instant::now() + timeout;
    loop {
        match tokio::time::timeout_at(end, conn.next_event()).await {
            Err(_) => bail!("no such event within {timeout:?}"),
            Ok(None) => bail!("the connection closed first: {:?}", conn.core().phase()),
            Ok(Some(event)) if want(&event) => return Ok(event),
            Ok(Some(_)) => {}
        }
    }
}

/// Waits for `Welcome` (or says why the session ended instead).
pub async fn welcome(conn: &mut Connection) -> anyhow::Result<u32> {
    let event = event_where(conn, Duration::from_secs(10), |e| {
        matches!(e, ClientEvent::Welcome { .. } | ClientEvent::Closed { .. })
    })
    .await?;
    match event {
        ClientEvent::Welcome { avatar, .. } => Ok(avatar),
        ClientEvent::Closed { reason } => bail!("closed instead of welcomed: {reason}"),
        _ => bail!("unexpected {event:?}"),
    }
}

/// Waits for `Welcome`: the client id the server gave this session (what
/// `kick`, `players` and the logs name it by).
pub async fn welcomed_id(conn: &mut Connection) -> anyhow::Result<u32> {
    let event = event_where(conn, WAIT, |e| {
        matches!(e, ClientEvent::Welcome { .. } | ClientEvent::Closed { .. })
    })
    .await?;
    match event {
        ClientEvent::Welcome { client_id, .. } => Ok(client_id),
        other => bail!("not welcomed: {other:?}"),
    }
}

/// The reason the session ends with (a `Kick`), within `timeout`.
pub async fn closed_reason(conn: &mut Connection, timeout: Duration) -> anyhow::Result<String> {
    let end = tokio::time::Instant::now() + timeout;
    loop {
        match tokio::time::timeout_at(end, conn.next_event()).await {
            Err(_) => bail!("not closed within {timeout:?}"),
            Ok(None) => bail!("the connection ended without a reason"),
            Ok(Some(ClientEvent::Closed { reason })) => return Ok(reason),
            Ok(Some(_)) => {}
        }
    }
}

/// Writes a 32-byte token secret into `dir` and returns its path.
pub fn write_secret(dir: &Path) -> anyhow::Result<String> {
    let path = dir.join("secret");
    std::fs::create_dir_all(dir)?;
    std::fs::write(&path, b"a test secret of thirty-two byte")?;
    Ok(path.to_str().context("UTF-8 path")?.to_string())
}

/// A fresh token from `quiver-server token`.
pub fn issue_token(secret: &str, client_id: u64, name: &str, ttl: u64) -> anyhow::Result<String> {
    let id = client_id.to_string();
    let ttl = ttl.to_string();
    let (status, stdout, stderr) = run_server(&[
        "token",
        "--secret-file",
        secret,
        "--client-id",
        &id,
        "--ttl",
        &ttl,
        "--name",
        name,
    ])?;
    anyhow::ensure!(status.success(), "token failed: {stderr}");
    Ok(stdout.trim().to_string())
}
