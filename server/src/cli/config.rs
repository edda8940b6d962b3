//! `quiver-server --config server.toml`: the serve settings from a file, with
//! the flags' names as keys (`tick-hz = 60`). Unknown keys and bad values are
//! errors naming the file, the key and why. Flags override the file.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::step_budget::SlowWorld;
use crate::net::RetryPolicy;

/// A bad config file.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{}: {}{reason}", file.display(), key.as_ref().map(|k| format!("`{k}`: ")).unwrap_or_default())]
pub struct ConfigFileError {
    pub file: PathBuf,
    pub key: Option<String>,
    pub reason: String,
}

/// The settings a file may give; every one optional.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct FileSettings {
    pub bind: Option<SocketAddr>,
    pub scene: Option<String>,
    pub tick_hz: Option<u32>,
    pub snapshot_hz: Option<u32>,
    pub max_clients: Option<usize>,
    /// kbit/s per client; 0: no limit.
    pub client_kbps: Option<u32>,
    /// Metres; 0: no limit.
    pub interest_radius: Option<f64>,
    pub data_dir: Option<PathBuf>,
    pub auth_secret_file: Option<PathBuf>,
    pub admin_token_file: Option<PathBuf>,
    pub insecure_open: Option<bool>,
    pub max_inputs_per_sec: Option<u32>,
    pub max_bytes_per_sec: Option<u32>,
    pub state_file: Option<PathBuf>,
    pub save_every: Option<u64>,
    pub quic_retry: Option<RetryPolicy>,
    pub slow_world: Option<SlowWorld>,
    pub http: Option<SocketAddr>,
    pub http_token_file: Option<PathBuf>,
    pub max_spectators: Option<usize>,
    pub agones: Option<bool>,
    /// Seconds.
    pub agones_timeout: Option<u64>,
    /// Seconds.
    pub exit_when_empty: Option<u64>,
}

impl FileSettings {
    /// Reads and checks `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigFileError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigFileError {
            file: path.to_path_buf(),
            key: None,
            reason: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// Parses `text` (from `path`, for messages) and checks every value.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigFileError> {
        let fail = |key: Option<String>, reason: String| ConfigFileError {
            file: path.to_path_buf(),
            key,
            reason,
        };
        let deserializer = toml::de::Deserializer::parse(text)
            .map_err(|e| fail(None, format!("TOML syntax error: {}", e.message())))?;
        let settings: Self = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let key = (e.path().iter().next().is_some()).then(|| e.path().to_string());
            fail(key, e.inner().message().to_string())
        })?;
        settings
            .check()
            .map_err(|(key, reason)| fail(Some(key.to_string()), reason))?;
        Ok(settings)
    }

    fn check(&self) -> Result<(), (&'static str, String)> {
        let in_range = |key, value: Option<u64>, max: u64| match value {
            Some(v) if !(1..=max).contains(&v) => Err((key, format!("{v} is not in 1..={max}"))),
            _ => Ok(()),
        };
        in_range("tick-hz", self.tick_hz.map(u64::from), 1000)?;
        in_range("snapshot-hz", self.snapshot_hz.map(u64::from), 1000)?;
        in_range("max-clients", self.max_clients.map(|v| v as u64), 100_000)?;
        let rate = |v: Option<u32>| v.map(u64::from);
        in_range(
            "max-inputs-per-sec",
            rate(self.max_inputs_per_sec),
            1_000_000,
        )?;
        in_range(
            "max-bytes-per-sec",
            rate(self.max_bytes_per_sec),
            u64::from(u32::MAX),
        )?;
        in_range("save-every", self.save_every, 86_400)?;
        in_range("agones-timeout", self.agones_timeout, 3_600)?;
        in_range("exit-when-empty", self.exit_when_empty, 86_400)?;
        if let (Some(tick), Some(snapshot)) = (self.tick_hz, self.snapshot_hz)
            && snapshot > tick
        {
            return Err((
                "snapshot-hz",
                format!("{snapshot} is above tick-hz ({tick}): at most one snapshot per tick"),
            ));
        }
        if self.scene.as_deref().is_some_and(|s| s.trim().is_empty()) {
            return Err(("scene", "must name a built-in scene or a file".into()));
        }
        if self
            .data_dir
            .as_deref()
            .is_some_and(|d| d.as_os_str().is_empty())
        {
            return Err(("data-dir", "must not be empty".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<FileSettings, ConfigFileError> {
        FileSettings::parse(text, Path::new("server.toml"))
    }

    #[test]
    fn every_key_is_read() {
        let s = parse(
            r#"
bind = "127.0.0.1:5000"
scene = "rope-bridge"
tick-hz = 120
snapshot-hz = 20
max-clients = 8
data-dir = "/tmp/q"
auth-secret-file = "/etc/quiver/secret"
admin-token-file = "/etc/quiver/admin"
insecure-open = false
max-inputs-per-sec = 120
max-bytes-per-sec = 32768
state-file = "/var/lib/quiver/world.state"
save-every = 10
"#,
        )
        .expect("valid");
        assert_eq!(
            s.auth_secret_file,
            Some(PathBuf::from("/etc/quiver/secret"))
        );
        assert_eq!(s.admin_token_file, Some(PathBuf::from("/etc/quiver/admin")));
        assert_eq!(s.insecure_open, Some(false));
        assert_eq!(
            (s.max_inputs_per_sec, s.max_bytes_per_sec, s.save_every),
            (Some(120), Some(32768), Some(10))
        );
        assert_eq!(
            s.state_file,
            Some(PathBuf::from("/var/lib/quiver/world.state"))
        );
        assert_eq!(s.bind, Some(SocketAddr::from(([127, 0, 0, 1], 5000))));
        assert_eq!(s.scene.as_deref(), Some("rope-bridge"));
        assert_eq!(
            (s.tick_hz, s.snapshot_hz, s.max_clients),
            (Some(120), Some(20), Some(8))
        );
        assert_eq!(s.data_dir, Some(PathBuf::from("/tmp/q")));
        assert_eq!(parse("").expect("empty is fine"), FileSettings::default());
    }

    #[test]
    fn errors_name_the_file_the_key_and_why() {
        let message = |text: &str| parse(text).expect_err(text).to_string();
        let m = message("tick_rate = 5");
        assert!(m.starts_with("server.toml: "), "{m}");
        assert!(m.contains("unknown field `tick_rate`"), "{m}");
        let m = message("tick-hz = 0");
        assert!(m.contains("`tick-hz`: 0 is not in 1..=1000"), "{m}");
        let m = message("tick-hz = \"fast\"");
        assert!(m.contains("`tick-hz`"), "{m}");
        let m = message("bind = \"localhost\"");
        assert!(m.contains("`bind`"), "{m}");
        let m = message("tick-hz = 30\nsnapshot-hz = 60");
        assert!(m.contains("`snapshot-hz`: 60 is above tick-hz (30)"), "{m}");
        let m = message("max-clients = -1");
        assert!(m.contains("`max-clients`"), "{m}");
        let m = message("save-every = 0");
        assert!(m.contains("`save-every`: 0 is not in 1..=86400"), "{m}");
        let m = message("max-inputs-per-sec = 0");
        assert!(m.contains("`max-inputs-per-sec`"), "{m}");
        let m = message("tick-hz = ");
        assert!(m.contains("TOML syntax error"), "{m}");
    }
}
