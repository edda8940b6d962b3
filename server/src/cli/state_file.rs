//! `--state-file F`: the saved world on disk. The file is `MAGIC` then the
//! bincode of a [`SavedState`]; it is written atomically (a temporary file in
//! the same directory, written, fsynced, renamed over `F`, the directory
//! fsynced), so a crash at any moment leaves the last complete save.
//! `quiver-server state-dump F` prints one.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::core::SavedState;

/// The first bytes of every state file.
pub const MAGIC: &[u8; 8] = b"QUIVSTAT";
/// Largest state file read (bytes): 40 million particles' worth.
pub const MAX_STATE_FILE: usize = 2 << 30;

fn config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_STATE_FILE>,
> {
    bincode::config::standard().with_limit::<MAX_STATE_FILE>()
}

/// A state file that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    #[error("cannot {what} the state file {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} is not a Quiver state file: {reason}", path.display())]
    Corrupt { path: PathBuf, reason: String },
}

fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> StateFileError {
    let path = path.to_path_buf();
    move |source| StateFileError::Io { what, path, source }
}

/// Writes `state` to `path` atomically.
pub fn save(path: &Path, state: &SavedState) -> Result<(), StateFileError> {
    let mut bytes = MAGIC.to_vec();
    bincode::serde::encode_into_std_write(state, &mut bytes, config()).map_err(|e| {
        StateFileError::Corrupt {
            path: path.to_path_buf(),
            reason: format!("cannot encode: {e}"),
        }
    })?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "state".into());
    let temporary = path.with_file_name(format!(".{name}.tmp"));
    let mut file = File::create(&temporary).map_err(io("create", &temporary))?;
    file.write_all(&bytes).map_err(io("write", &temporary))?;
    file.sync_all().map_err(io("fsync", &temporary))?;
    drop(file);
    fs::rename(&temporary, path).map_err(io("rename into place", path))?;
    // The rename itself is durable once the directory is synced.
    let directory = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(dir) = File::open(directory) {
        let _ = dir.sync_all();
    }
    Ok(())
}

/// Reads the state in `path`; `Ok(None)` when there is no such file.
pub fn load(path: &Path) -> Result<Option<SavedState>, StateFileError> {
    let bytes = match fs::read(path) {
        Ok(bytes) => bytes,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io("read", path)(e)),
    };
    let corrupt = |reason: String| StateFileError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    let body = bytes
        .strip_prefix(MAGIC.as_slice())
        .ok_or_else(|| corrupt("it does not start with QUIVSTAT".into()))?;
    let (state, used): (SavedState, usize) = bincode::serde::decode_from_slice(body, config())
        .map_err(|e| corrupt(format!("cannot decode: {e}")))?;
    if used != body.len() {
        return Err(corrupt(format!("{} trailing bytes", body.len() - used)));
    }
    Ok(Some(state))
}

/// `quiver-server state-dump F`: the state as text, one line per particle
/// with every coordinate's exact bits.
pub fn dump(state: &SavedState, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "format: {}", state.format)?;
    writeln!(out, "scene-sha256: {}", hex::encode(state.scene_sha256))?;
    writeln!(out, "tick: {}", state.tick)?;
    writeln!(out, "tick-hz: {}", state.tick_hz)?;
    writeln!(out, "time: {:?}", state.time)?;
    writeln!(out, "steps: {}", state.steps)?;
    writeln!(out, "particles: {}", state.positions.len())?;
    writeln!(out, "state-sha256: {}", state.digest())?;
    for (i, (p, q)) in state.positions.iter().zip(&state.previous).enumerate() {
        writeln!(
            out,
            "{i} {:?} {:?} {:?} {:?} {:?} {:?}",
            p[0], p[1], p[2], q[0], q[1], q[2]
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::STATE_FORMAT;

    fn state() -> SavedState {
        SavedState {
            format: STATE_FORMAT,
            scene_sha256: [3; 32],
            tick: 77,
            tick_hz: 60,
            time: 77.0 / 60.0,
            steps: 77,
            positions: vec![[0.1, -2.5, 1e-300], [f64::MIN_POSITIVE, 3.0, 4.0]],
            previous: vec![[0.1, -2.4, 0.0], [0.0, 3.0, 4.5]],
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("quiver-state-{name}-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    #[test]
    fn a_saved_state_loads_bit_for_bit_and_no_temporary_is_left() {
        let dir = scratch("roundtrip");
        let path = dir.join("world.state");
        save(&path, &state()).expect("save");
        save(&path, &state()).expect("save over an older one");
        assert_eq!(load(&path).expect("load"), Some(state()));
        let names: Vec<_> = fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("world.state")]);
        assert_eq!(load(&dir.join("absent")).expect("no file"), None);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_damaged_file_is_an_error_naming_it() {
        let dir = scratch("damaged");
        let path = dir.join("world.state");
        save(&path, &state()).expect("save");
        let bytes = fs::read(&path).expect("read");
        fs::write(&path, &bytes[..bytes.len() - 3]).expect("truncate");
        let message = load(&path).expect_err("truncated").to_string();
        assert!(message.contains("world.state"), "{message}");
        fs::write(&path, b"hello").expect("write");
        let message = load(&path).expect_err("not ours").to_string();
        assert!(message.contains("QUIVSTAT"), "{message}");
        let _ = fs::remove_dir_all(&dir);
    }
}
