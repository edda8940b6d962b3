//! `--state-file F`: the saved world on disk, a file that proves itself.
//!
//! The file is [`MAGIC`], then the SHA-256 of the rest, then the bincode of
//! a [`SavedState`]: any damage (a flipped bit, a cut, another program's
//! write) fails the checksum and the file is refused by name, never resumed
//! as some other world. Each save is a new generation written atomically (a
//! temporary file in the same directory, written, fsynced, renamed over `F`,
//! the directory fsynced), and the generation it replaces is kept as
//! `F.prev` (hard-linked before the rename, so `F` exists at every moment):
//! a crash at any moment leaves the last complete save, and a damaged `F`
//! leaves the one before it to go back to.
//!
//! A server holds an exclusive lock on `F.lock` for as long as it runs
//! ([`StateLock`]), so a second server given the same file refuses to start
//! instead of saving over the first one's world; a file in a missing
//! directory is refused at start, not at the first save.
//! `quiver-server state-dump F` prints one.

use std::fs::{self, File, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::core::SavedState;

/// The first bytes of every state file.
pub const MAGIC: &[u8; 8] = b"QUIVSTAT";
/// Bytes of the checksum after [`MAGIC`].
const CHECKSUM: usize = 32;
/// Largest state file read (bytes): 40 million particles' worth.
pub const MAX_STATE_FILE: usize = 2 << 30;

fn config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_STATE_FILE>,
> {
    bincode::config::standard().with_limit::<MAX_STATE_FILE>()
}

/// A state file that cannot be written, read, trusted or locked.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    #[error("cannot {what} the state file {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} is not a Quiver state file: {reason}; {}", path.display(), what_now(path))]
    Corrupt { path: PathBuf, reason: String },
    #[error("cannot encode the world for {}: {reason}", path.display())]
    Encode { path: PathBuf, reason: String },
    #[error(
        "{} is damaged: its SHA-256 checksum does not match its contents; {}",
        path.display(),
        what_now(path)
    )]
    Checksum { path: PathBuf },
    #[error(
        "{} is missing but its previous generation {} is there; {}",
        path.display(),
        previous(path).display(),
        what_now(path)
    )]
    OnlyPrevious { path: PathBuf },
    #[error("the state file's directory {} does not exist", directory.display())]
    NoDirectory { directory: PathBuf },
    #[error(
        "the state file {} is in use by another server (it holds the lock on {})",
        path.display(),
        lock_path(path).display()
    )]
    InUse { path: PathBuf },
}

/// What an operator can do about a damaged or missing file.
fn what_now(path: &Path) -> String {
    let previous = previous(path);
    if previous.exists() {
        format!(
            "the save before it is kept in {}: copy it over {} to resume from there, \
             or remove both to start afresh",
            previous.display(),
            path.display()
        )
    } else {
        format!("remove {} to start afresh", path.display())
    }
}

fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> StateFileError {
    let path = path.to_path_buf();
    move |source| StateFileError::Io { what, path, source }
}

/// `F` with `suffix` appended to its name, beside it.
fn beside(path: &Path, prefix: &str, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "state".into());
    path.with_file_name(format!("{prefix}{name}{suffix}"))
}

/// Where the generation before `F` is kept: `F.prev`.
pub fn previous(path: &Path) -> PathBuf {
    beside(path, "", ".prev")
}

/// The lock file of `F`: `F.lock`.
pub fn lock_path(path: &Path) -> PathBuf {
    beside(path, "", ".lock")
}

fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The exclusive lock on a state file, held while it lives (the lock file
/// stays behind: removing it would let a second server lock a new one
/// while the first still holds the old).
#[derive(Debug)]
pub struct StateLock {
    _file: File,
}

/// Locks `path` for this server: refused when its directory is missing or
/// another server holds the lock.
pub fn lock(path: &Path) -> Result<StateLock, StateFileError> {
    let directory = directory_of(path);
    if !directory.is_dir() {
        return Err(StateFileError::NoDirectory {
            directory: directory.to_path_buf(),
        });
    }
    let lock = lock_path(path);
    let file = fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock)
        .map_err(io("create the lock file of", path))?;
    match file.try_lock() {
        Ok(()) => Ok(StateLock { _file: file }),
        Err(TryLockError::WouldBlock) => Err(StateFileError::InUse {
            path: path.to_path_buf(),
        }),
        Err(TryLockError::Error(e)) => Err(io("lock", path)(e)),
    }
}

/// The bytes of a state file holding `state`.
pub fn encode(state: &SavedState) -> Result<Vec<u8>, bincode::error::EncodeError> {
    let body = bincode::serde::encode_to_vec(state, config())?;
    let mut bytes = Vec::with_capacity(MAGIC.len() + CHECKSUM + body.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&Sha256::digest(&body));
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// The state in a state file's `bytes` (read from `path`, named in errors).
pub fn decode(bytes: &[u8], path: &Path) -> Result<SavedState, StateFileError> {
    let corrupt = |reason: String| StateFileError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    let rest = bytes
        .strip_prefix(MAGIC.as_slice())
        .ok_or_else(|| corrupt("it does not start with QUIVSTAT".into()))?;
    let (checksum, body) = rest
        .split_at_checked(CHECKSUM)
        .ok_or_else(|| corrupt(format!("it ends before its {CHECKSUM}-byte checksum")))?;
    if Sha256::digest(body).as_slice() != checksum {
        return Err(StateFileError::Checksum {
            path: path.to_path_buf(),
        });
    }
    let (state, used): (SavedState, usize) = bincode::serde::decode_from_slice(body, config())
        .map_err(|e| corrupt(format!("cannot decode: {e}")))?;
    if used != body.len() {
        return Err(corrupt(format!("{} trailing bytes", body.len() - used)));
    }
    Ok(state)
}

/// Writes `state` to `path` as a new generation, keeping the one it
/// replaces as [`previous`].
pub fn save(path: &Path, state: &SavedState) -> Result<(), StateFileError> {
    let bytes = encode(state).map_err(|e| StateFileError::Encode {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let temporary = beside(path, ".", ".tmp");
    let mut file = File::create(&temporary).map_err(io("create", &temporary))?;
    file.write_all(&bytes).map_err(io("write", &temporary))?;
    file.sync_all().map_err(io("fsync", &temporary))?;
    drop(file);
    if path.exists() {
        // A second name for the current generation, moved over the last
        // one kept: `F` itself is never missing.
        let keep = beside(path, ".", ".prev.tmp");
        let _ = fs::remove_file(&keep);
        fs::hard_link(path, &keep).map_err(io("keep the previous generation of", path))?;
        fs::rename(&keep, previous(path)).map_err(io("keep the previous generation of", path))?;
    }
    fs::rename(&temporary, path).map_err(io("rename into place", path))?;
    // The renames themselves are durable once the directory is synced.
    if let Ok(dir) = File::open(directory_of(path)) {
        let _ = dir.sync_all();
    }
    Ok(())
}

/// Reads the state in `path`; `Ok(None)` when there is no such file and no
/// previous generation either (a first start).
pub fn load(path: &Path) -> Result<Option<SavedState>, StateFileError> {
    match fs::read(path) {
        Ok(bytes) => decode(&bytes, path).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if previous(path).exists() {
                Err(StateFileError::OnlyPrevious {
                    path: path.to_path_buf(),
                })
            } else {
                Ok(None)
            }
        }
        Err(e) => Err(io("read", path)(e)),
    }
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
    fn a_saved_state_loads_bit_for_bit_and_the_previous_generation_is_kept() {
        let dir = scratch("roundtrip");
        let path = dir.join("world.state");
        let older = SavedState {
            tick: 76,
            ..state()
        };
        save(&path, &older).expect("save");
        save(&path, &state()).expect("save over an older one");
        assert_eq!(load(&path).expect("load"), Some(state()));
        assert_eq!(load(&previous(&path)).expect("load"), Some(older));
        let mut names: Vec<_> = fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        names.sort();
        let expected: Vec<std::ffi::OsString> =
            vec!["world.state".into(), "world.state.prev".into()];
        assert_eq!(names, expected, "no temporary is left");
        assert_eq!(load(&dir.join("absent")).expect("no file"), None);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn every_flipped_byte_is_refused_and_names_the_file() {
        let path = Path::new("world.state");
        let bytes = encode(&state()).expect("encode");
        assert_eq!(decode(&bytes, path).expect("intact"), state());
        for at in 0..bytes.len() {
            for bit in [0x01u8, 0x80] {
                let mut damaged = bytes.clone();
                damaged[at] ^= bit;
                let message = decode(&damaged, path)
                    .expect_err("a flipped bit is found")
                    .to_string();
                assert!(message.contains("world.state"), "{message}");
            }
        }
        let message = decode(&bytes[..bytes.len() - 3], path)
            .expect_err("truncated")
            .to_string();
        assert!(message.contains("checksum does not match"), "{message}");
        let message = decode(b"hello", path).expect_err("not ours").to_string();
        assert!(message.contains("QUIVSTAT"), "{message}");
        let message = decode(b"QUIVSTAT1234", path).expect_err("cut").to_string();
        assert!(
            message.contains("ends before its 32-byte checksum"),
            "{message}"
        );
    }

    #[test]
    fn a_damaged_file_points_to_the_previous_generation() {
        let dir = scratch("damaged");
        let path = dir.join("world.state");
        save(&path, &state()).expect("save");
        save(&path, &state()).expect("save again");
        let mut bytes = fs::read(&path).expect("read");
        let last = bytes.len() - 1;
        bytes[last] ^= 0x10;
        fs::write(&path, &bytes).expect("damage");
        let message = load(&path).expect_err("damaged").to_string();
        assert!(message.contains("checksum does not match"), "{message}");
        assert!(message.contains("world.state.prev"), "{message}");
        fs::remove_file(&path).expect("remove");
        let message = load(&path).expect_err("only the previous").to_string();
        assert!(
            message.contains("is missing but its previous generation"),
            "{message}"
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_second_lock_is_refused_until_the_first_is_dropped() {
        let dir = scratch("lock");
        let path = dir.join("world.state");
        let first = lock(&path).expect("first lock");
        let message = lock(&path).expect_err("second lock").to_string();
        assert!(message.contains("in use by another server"), "{message}");
        drop(first);
        let _again = lock(&path).expect("free again");
        let message = lock(&dir.join("no-such-dir").join("world.state"))
            .expect_err("missing directory")
            .to_string();
        assert!(
            message.contains("no-such-dir") && message.contains("does not exist"),
            "{message}"
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
