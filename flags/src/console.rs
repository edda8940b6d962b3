//! How both binaries speak to a person or a log shipper, one way for both:
//!
//! - an error is one line, `error: ` then each cause once ([`error_line`]):
//!   an error type whose message already includes its source's text (as
//!   many do, `cannot listen on ADDR: Address in use`) does not get it twice;
//!   no backtrace, since these are the user's errors and not the program's,
//!   unless `QUIVER_BACKTRACE=1` asks for one ([`backtrace_asked`]);
//! - logs go to standard error, as text or, with `--log-format json`, one
//!   JSON object a line with the fields (`client`, `name`, `reason`) apart.

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

/// `--log-format`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line.
    Json,
}

/// The logging flags both binaries take, declared once so that
/// `--log-format` (and `QUIVER_LOG_FORMAT`) means the same on both.
/// `#[command(flatten)]` it into a binary's top-level parser; it is global,
/// so it may follow the subcommand.
#[derive(Clone, Copy, Debug, Default, clap::Args)]
pub struct LogArgs {
    /// Logs on standard error as text or as one JSON object a line
    #[arg(
        long,
        global = true,
        value_enum,
        default_value = "text",
        env = "QUIVER_LOG_FORMAT"
    )]
    pub log_format: LogFormat,
}

impl LogArgs {
    /// Starts logging as these flags say, at `RUST_LOG`'s levels or else at
    /// `default_level`.
    pub fn init(self, default_level: &str) {
        init_logging(self.log_format, default_level);
    }
}

/// Logs to standard error in `format`, at `RUST_LOG`'s levels or else at
/// `default_level`.
pub fn init_logging(format: LogFormat, default_level: &str) {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_level));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder.with_ansi(std::io::stderr().is_terminal()).init(),
        LogFormat::Json => builder.json().with_ansi(false).init(),
    }
}

/// `error` and its causes on one line, each cause's text once.
pub fn error_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut line = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        source = cause.source();
    }
    line
}

/// `QUIVER_BACKTRACE=1`: print an error's backtrace after its line.
pub fn backtrace_asked() -> bool {
    std::env::var_os("QUIVER_BACKTRACE").is_some_and(|v| v == "1")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot listen on 127.0.0.1:4480: {0}")]
    struct Bind(#[source] std::io::Error);

    #[derive(Debug, thiserror::Error)]
    #[error("cannot start")]
    struct Start(#[source] Bind);

    #[derive(Debug, clap::Parser)]
    struct Binary {
        #[command(flatten)]
        log: LogArgs,
        #[command(subcommand)]
        command: Option<Sub>,
    }

    #[derive(Debug, clap::Subcommand)]
    enum Sub {
        Run,
    }

    fn parsed(args: &[&str]) -> Result<LogFormat, clap::Error> {
        use clap::Parser;
        Binary::try_parse_from(args).map(|b| b.log.log_format)
    }

    #[test]
    fn log_format_is_read_before_or_after_the_subcommand() -> Result<(), clap::Error> {
        // QUIVER_LOG_FORMAT would change the default; CI never sets it.
        if std::env::var_os("QUIVER_LOG_FORMAT").is_none() {
            assert_eq!(parsed(&["bin"])?, LogFormat::Text);
        }
        assert_eq!(
            parsed(&["bin", "--log-format", "json", "run"])?,
            LogFormat::Json
        );
        assert_eq!(
            parsed(&["bin", "run", "--log-format", "json"])?,
            LogFormat::Json
        );
        match parsed(&["bin", "--log-format", "xml"]) {
            Ok(format) => panic!("xml was read as {format:?}"),
            Err(refused) => assert!(refused.to_string().contains("xml"), "{refused}"),
        }
        Ok(())
    }

    #[test]
    fn each_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::AddrInUse, "Address already in use");
        let error = Start(Bind(io));
        assert_eq!(
            error_line(&error),
            "cannot start: cannot listen on 127.0.0.1:4480: Address already in use"
        );
    }
}
