//! Helpers for Quiver's integration tests: a simulated network link and a
//! harness that runs the server and client cores over it with a hand-driven
//! clock; scratch directories; the CSV that `quiver-server simulate` writes;
//! `rope-bridge` stripped to a bare loop, the engine's pay-for-use yardstick;
//! a crowd of in-memory players for the server's tick measurements;
//! connection floods on loopback for the hostile tests; a stand-in for
//! Agones's SDK server (`agones_sidecar`).
//! Tests that run a binary live in that binary's package (`server/tests/`),
//! where cargo builds it and sets `CARGO_BIN_EXE_<name>`.

pub mod agones_sidecar;
pub mod bare_rope;
pub mod browser;
pub mod crowd;
pub mod flood;
pub mod harness;
pub mod link;
pub mod netcode;
pub mod relay;

use std::path::{Path, PathBuf};

/// A fresh, empty directory under the system temp dir, unique to this process
/// and `tag`, removed again when dropped (so test runs leave nothing behind).
pub fn scratch_dir(tag: &str) -> ScratchDir {
    let path = std::env::temp_dir().join(format!("quiver-tests-{}-{tag}", std::process::id()));
    if path.exists() {
        std::fs::remove_dir_all(&path).expect("remove an old scratch directory");
    }
    std::fs::create_dir_all(&path).expect("create a scratch directory");
    ScratchDir { path }
}

/// A directory that is deleted with its contents on drop.
#[derive(Debug)]
pub struct ScratchDir {
    path: PathBuf,
}

impl std::ops::Deref for ScratchDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for ScratchDir {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        // Best effort: a failure to clean up must not fail the test.
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// One data row of a `simulate` CSV.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    pub step: u64,
    pub time: f64,
    pub particle: usize,
    pub position: [f64; 3],
}

/// Reads a `simulate` CSV: the header line and the rows.
pub fn read_csv(path: &Path) -> (String, Vec<Row>) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().to_owned();
    let rows = lines.map(parse_row).collect();
    (header, rows)
}

fn parse_row(line: &str) -> Row {
    let fields: Vec<&str> = line.split(',').collect();
    assert_eq!(fields.len(), 6, "a row has 6 fields: {line}");
    let number = |i: usize| -> f64 {
        fields[i]
            .parse()
            .unwrap_or_else(|e| panic!("field {i} of `{line}`: {e}"))
    };
    Row {
        step: fields[0]
            .parse()
            .unwrap_or_else(|e| panic!("step of `{line}`: {e}")),
        time: number(1),
        particle: fields[2]
            .parse()
            .unwrap_or_else(|e| panic!("particle of `{line}`: {e}")),
        position: [number(3), number(4), number(5)],
    }
}
