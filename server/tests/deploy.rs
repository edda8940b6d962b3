//! The deployment files name settings the real binary has: every `QUIVER_*`
//! variable the `Dockerfile` and `deploy/agones/fleet.yaml` set (and the
//! ones `deploy/docker-smoke` passes) is one that `quiver-server --help` lists
//! as a flag's `[env: ...]`. A renamed flag would otherwise leave an image or
//! a fleet whose setting is silently ignored, since clap does not look at
//! variables it does not know.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use anyhow::{Context, ensure};

/// The `QUIVER_*` names a file mentions.
fn quiver_variables(text: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    let mut rest = text;
    while let Some(at) = rest.find("QUIVER_") {
        let tail = &rest[at..];
        let end = tail
            .find(|c: char| !(c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'))
            .unwrap_or(tail.len());
        // `QUIVER_*` in prose names the family, not a variable.
        if end > "QUIVER_".len() {
            names.insert(tail[..end].to_string());
        }
        rest = &tail[end..];
    }
    names
}

/// The variables of every flag of `quiver-server` (the default command's).
fn known_variables() -> anyhow::Result<BTreeSet<String>> {
    let output = Command::new(env!("CARGO_BIN_EXE_quiver-server"))
        .arg("--help")
        .output()
        .context("run quiver-server --help")?;
    ensure!(
        output.status.success(),
        "quiver-server --help failed: {output:?}"
    );
    let help = String::from_utf8(output.stdout).context("help is UTF-8")?;
    Ok(help
        .lines()
        .filter_map(|line| line.trim().strip_prefix("[env: "))
        .filter_map(|rest| rest.split('=').next())
        .map(str::to_string)
        .collect())
}

#[test]
fn the_image_the_fleet_and_the_smoke_test_set_only_variables_the_server_reads() -> anyhow::Result<()>
{
    let known = known_variables()?;
    ensure!(
        known.contains("QUIVER_BIND") && known.len() > 10,
        "the help lists too few variables to check against: {known:?}"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for file in [
        "Dockerfile",
        "deploy/agones/fleet.yaml",
        "deploy/docker-smoke",
    ] {
        let text =
            std::fs::read_to_string(root.join(file)).with_context(|| format!("read {file}"))?;
        let used = quiver_variables(&text);
        ensure!(!used.is_empty(), "{file} sets no QUIVER_* variable");
        let unknown: Vec<_> = used
            .iter()
            // The smoke script's own switch, read by the script, not the server.
            .filter(|name| name.as_str() != "QUIVER_STANDIN_BASES")
            .filter(|name| !known.contains(*name))
            .collect();
        ensure!(
            unknown.is_empty(),
            "{file} sets {unknown:?}, which no quiver-server flag reads"
        );
    }
    Ok(())
}

#[test]
fn variables_are_read_off_any_text() {
    let names = quiver_variables(
        "every QUIVER_* one: ENV QUIVER_BIND=0.0.0.0:4433 \\\n  QUIVER_HTTP=x\n- name: QUIVER_TICK_HZ",
    );
    let expected: BTreeSet<String> = ["QUIVER_BIND", "QUIVER_HTTP", "QUIVER_TICK_HZ"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(names, expected);
}
