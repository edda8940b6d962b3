//! Pictures through the real browser: headless Chromium loads the page and
//! writes a PNG (`chromium --screenshot`), so what the docs show is what a
//! person sees. The page is given a virtual-time budget to fetch the
//! recording and draw; Chromium runs with a fresh profile and every
//! background fetch off (a closed network would otherwise stall it on
//! look-ups), and is killed if it overruns.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The flags every headless Chromium of the project runs with (the tests'
/// WebDriver sessions too): no sandbox (containers, root), software GL,
/// and nothing that reaches the network on its own.
pub const CHROMIUM_FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
];

/// Names Chromium goes by, looked up on the PATH in turn (or `QUIVER_CHROMIUM`).
const CANDIDATES: &[&str] = &["chromium", "chromium-browser", "google-chrome"];

#[derive(Debug, thiserror::Error)]
pub enum BrowserError {
    #[error(
        "no Chromium found (looked for {}; set QUIVER_CHROMIUM, or `apt-get install chromium`)",
        CANDIDATES.join(", ")
    )]
    NotFound,
    #[error("cannot run {}: {source}", path.display())]
    Spawn {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("Chromium did not finish within {0:?}")]
    Timeout(Duration),
    #[error("Chromium exited with {status} and wrote no {}: {stderr}", out.display())]
    Failed {
        status: std::process::ExitStatus,
        out: PathBuf,
        stderr: String,
    },
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

/// The Chromium to run: `QUIVER_CHROMIUM`, else the first of the usual
/// names on the PATH.
pub fn find_chromium() -> Result<PathBuf, BrowserError> {
    if let Some(path) = std::env::var_os("QUIVER_CHROMIUM") {
        return Ok(PathBuf::from(path));
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in CANDIDATES {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return Ok(candidate);
            }
        }
    }
    Err(BrowserError::NotFound)
}

/// A fresh, empty profile directory, removed when dropped.
#[derive(Debug)]
pub struct Profile(PathBuf);

impl Profile {
    pub fn new() -> Result<Self, BrowserError> {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("quiver-chromium-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|source| BrowserError::Io {
            what: format!("cannot make {}", dir.display()),
            source,
        })?;
        Ok(Self(dir))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Profile {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// How to take one picture.
#[derive(Clone, Debug)]
pub struct Shot {
    pub width: u32,
    pub height: u32,
    /// Virtual time the page gets to load and draw.
    pub budget: Duration,
    /// Wall time after which Chromium is killed.
    pub timeout: Duration,
}

impl Default for Shot {
    fn default() -> Self {
        Self {
            width: 960,
            height: 540,
            budget: Duration::from_secs(20),
            timeout: Duration::from_secs(120),
        }
    }
}

/// Loads `url` in headless Chromium and writes what it shows to `out` (PNG).
pub fn screenshot(url: &str, out: &Path, shot: &Shot) -> Result<(), BrowserError> {
    let chromium = find_chromium()?;
    let profile = Profile::new()?;
    let out_abs = std::path::absolute(out).map_err(|source| BrowserError::Io {
        what: format!("cannot resolve {}", out.display()),
        source,
    })?;
    let _ = std::fs::remove_file(&out_abs);
    let mut child = Command::new(&chromium)
        .args(CHROMIUM_FLAGS)
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--window-size={},{}", shot.width, shot.height))
        .arg(format!("--virtual-time-budget={}", shot.budget.as_millis()))
        .arg(format!("--screenshot={}", out_abs.display()))
        .arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|source| BrowserError::Spawn {
            path: chromium.clone(),
            source,
        })?;
    let stderr = child.stderr.take();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        if let Some(mut s) = stderr {
            let _ = std::io::Read::read_to_string(&mut s, &mut text);
        }
        text
    });
    let end = Instant::now() + shot.timeout;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() < end => std::thread::sleep(Duration::from_millis(50)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(BrowserError::Timeout(shot.timeout));
            }
            Err(source) => {
                return Err(BrowserError::Io {
                    what: "cannot wait for Chromium".into(),
                    source,
                });
            }
        }
    };
    let stderr = reader.join().unwrap_or_default();
    if !out_abs.is_file() {
        let last: Vec<&str> = stderr.lines().rev().take(5).collect();
        return Err(BrowserError::Failed {
            status,
            out: out.to_path_buf(),
            stderr: last.into_iter().rev().collect::<Vec<_>>().join(" | "),
        });
    }
    Ok(())
}
