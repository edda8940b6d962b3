//! `quiver-client`: bots and load tests against a Quiver server.
//!
//! - `quiver-client bot --server ADDR --cert-sha256 HEX --count N --duration 30s`
//! - `quiver-client load --server ADDR --cert-sha256 HEX --bots N --ramp PER_SEC --duration 30s`
//! - `quiver-client admin --server ADDR --cert-sha256 HEX --admin-token-file FILE players`
//! - `quiver-client load ... --shard 2/4 --report b.json` runs the second
//!   quarter of a load split over processes or machines;
//!   `quiver-client report merge a.json b.json ... --report all.json` reads
//!   their reports as one (percentiles from the merged histograms).
//!
//! `--server` takes `host:port` or `IP:port`. Errors are one line on
//! standard error ([`quiver_flags::console`]).
//!
//! Durations take a unit (`30s`, `500ms`, `1m`) or are a bare number of
//! seconds; percentages take a `%` ([`quiver_flags`]).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use quiver_client::bot::Behaviour;
use quiver_client::core::{ClientOptions, InputRate, PredictionScope};
use quiver_client::net::{CertPin, ConnectOptions, admin};
use quiver_client::swarm::attack::{self, AttackConfig, AttackOutcome};
use quiver_client::swarm::{self, Live, Names, Report, SwarmConfig, Thresholds};
use quiver_flags::console::{self, LogArgs};
use quiver_protocol::control::AdminCommand;
use quiver_protocol::token::TokenSecret;

#[derive(Parser, Debug)]
#[command(
    name = "quiver-client",
    version,
    about = "Bots and load tests for a Quiver server"
)]
struct Cli {
    /// Threads the bots run on [default: one per core]: each thread its own
    /// share of the bots on its own UDP socket, so that a bot's tasks never
    /// wake one another across threads; 1 runs them all on this thread
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(flatten)]
    log: LogArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run N bots, each a full client (interpolation and prediction on).
    Bot(BotArgs),
    /// Ramp up simulated players, show live counts, report, gate on limits.
    Load(LoadArgs),
    /// Hostile traffic from a process of its own, beside a `load` run
    /// (loopback only): garbage datagrams and forged-token connections.
    Attack(AttackArgs),
    /// One operator command to a running server, with its admin token.
    Admin(AdminArgs),
    /// Load reports: `merge` the reports of a load's shards into one.
    #[command(subcommand)]
    Report(ReportVerb),
}

#[derive(Subcommand, Debug)]
enum ReportVerb {
    /// Merge the JSON reports of `load --shard K/N` runs (or any load runs
    /// against one server): counts add, percentiles come from the merged
    /// histograms.
    Merge {
        /// The reports, as `load --report` wrote them.
        #[arg(required = true, num_args = 1..)]
        reports: Vec<PathBuf>,
        /// Write the merged JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
    },
}

/// `--shard K/N`: this process runs the K-th of N equal parts of a load.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Shard {
    k: usize,
    n: usize,
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    let wrong = || format!("`{text}` is not a shard: write K/N with 1 <= K <= N, like 2/4");
    let (k, n) = text.split_once('/').ok_or_else(wrong)?;
    let k: usize = k.trim().parse().map_err(|_| wrong())?;
    let n: usize = n.trim().parse().map_err(|_| wrong())?;
    if k == 0 || k > n {
        return Err(wrong());
    }
    Ok(Shard { k, n })
}

/// Which server, and how to trust it.
#[derive(Args, Debug, Clone)]
struct Target {
    /// The server's address: `host:port` or `IP:port` (e.g. localhost:4433).
    #[arg(long, value_name = "HOST:PORT")]
    server: String,
    /// The server's certificate (DER), as printed at its start.
    #[arg(
        long,
        conflicts_with = "cert_sha256",
        required_unless_present = "cert_sha256"
    )]
    cert: Option<PathBuf>,
    /// The SHA-256 of the server's certificate (hex), as printed at its start.
    #[arg(long)]
    cert_sha256: Option<String>,
}

impl Target {
    /// The server's first address and the pin.
    fn resolve(&self) -> Result<(SocketAddr, CertPin)> {
        let addr = quiver_client::net::resolve(&self.server)?;
        let pin = match (&self.cert, &self.cert_sha256) {
            (Some(path), _) => CertPin::from_der_file(path)
                .with_context(|| format!("--cert {}", path.display()))?,
            (None, Some(hex)) => CertPin::from_hex(hex).context("--cert-sha256")?,
            (None, None) => bail!("give --cert FILE or --cert-sha256 HEX"),
        };
        Ok((addr, pin))
    }
}

#[derive(Args, Debug)]
struct AdminArgs {
    #[command(flatten)]
    target: Target,
    /// The server's --admin-token-file (the same token).
    #[arg(long, value_name = "FILE", env = "QUIVER_ADMIN_TOKEN_FILE")]
    admin_token_file: PathBuf,
    /// The name the admin session joins under.
    #[arg(long, default_value = "admin")]
    name: String,
    #[command(subcommand)]
    command: AdminVerb,
}

#[derive(Subcommand, Debug)]
enum AdminVerb {
    /// Set the tick rate (Hz).
    TickRate { hz: u32 },
    /// Close a session (its id from `players`) with a reason.
    Kick { id: u32, reason: Vec<String> },
    /// Every session: id, name, state.
    Players,
    /// The server's status line: tick, rate, players, counters.
    Status,
}

impl AdminVerb {
    fn command(&self) -> AdminCommand {
        match self {
            AdminVerb::TickRate { hz } => AdminCommand::SetTickRate { hz: *hz },
            AdminVerb::Kick { id, reason } => AdminCommand::Kick {
                client: *id,
                reason: if reason.is_empty() {
                    "kicked by an admin".into()
                } else {
                    reason.join(" ")
                },
            },
            AdminVerb::Players => AdminCommand::Players,
            AdminVerb::Status => AdminCommand::Status,
        }
    }
}

/// The admin token in `path`, without surrounding whitespace.
fn admin_token(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--admin-token-file {}", path.display()))?;
    Ok(text.trim().to_string())
}

#[derive(Args, Debug)]
struct AttackArgs {
    /// The server's address (loopback only).
    #[arg(long)]
    server: SocketAddr,
    /// The SHA-256 of the server's certificate (hex), as printed at its start.
    #[arg(long)]
    cert_sha256: String,
    /// Random UDP datagrams at the server's port, and as many garbage
    /// datagrams inside a QUIC connection.
    #[arg(long, default_value_t = 10_000)]
    garbage: usize,
    /// Connection attempts with a forged token.
    #[arg(long, default_value_t = 100)]
    bad_tokens: usize,
    /// How long to wait before the attack (`8`, `8s`, `500ms`).
    #[arg(long, default_value = "0", value_parser = quiver_flags::duration)]
    after: Duration,
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args, Debug, Clone)]
struct ConnectArgs {
    #[command(flatten)]
    target: Target,
    /// Every bot's name (a connect token's name: `token --name`).
    #[arg(long, conflicts_with = "name_prefix")]
    name: Option<String>,
    /// The bots are named PREFIX0, PREFIX1, ...
    #[arg(long, default_value = "bot", value_name = "PREFIX")]
    name_prefix: String,
    /// A connect token, when the server asks for one.
    #[arg(long, conflicts_with = "mint_tokens")]
    token: Option<String>,
    /// Mint each bot its own token with this secret (the server's
    /// `--auth-secret-file`): client ids 1..=N, the bots' names, ten minutes.
    #[arg(long)]
    mint_tokens: Option<PathBuf>,
    /// What the bots do.
    #[arg(long, default_value = "wander")]
    behaviour: Behaviour,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// What each bot predicts besides its avatar: `avatar` (the static world
    /// only, as many game clients predict their player; the cheapest),
    /// `players` (also nearby players, replaying whenever one is in reach),
    /// `scene` (also the scene's bodies, as a physics game client does;
    /// about ten times the CPU per bot) or `none` (no prediction: pure load).
    /// The report names the scope.
    #[arg(long, default_value = "avatar", value_parser = parse_scope)]
    predict: Prediction,
    /// Input datagrams once per snapshot, carrying the inputs up to the next
    /// one (`snapshot`: half the datagrams and wake-ups), or every tick
    /// (`tick`, as a game client sends them).
    #[arg(long, value_enum, default_value = "snapshot")]
    input_rate: InputRateArg,
    /// Write the JSON report here.
    #[arg(long)]
    report: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct BotArgs {
    #[command(flatten)]
    connect: ConnectArgs,
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// How long each bot plays (`30`, `30s`, `2m`).
    #[arg(long, default_value = "30", value_parser = quiver_flags::duration)]
    duration: Duration,
}

#[derive(Args, Debug)]
struct LoadArgs {
    #[command(flatten)]
    connect: ConnectArgs,
    #[arg(long, default_value_t = 100)]
    bots: usize,
    /// Bots started per second (0: all at once).
    #[arg(long, default_value_t = 50.0)]
    ramp: f64,
    /// How long each bot plays once connected (`30`, `30s`, `2m`).
    #[arg(long, default_value = "30", value_parser = quiver_flags::duration)]
    duration: Duration,
    /// Fail when more of the snapshot datagrams the server sent than this
    /// are lost (a percentage: 1%).
    #[arg(long, value_parser = quiver_flags::percent)]
    max_loss: Option<f64>,
    /// Fail when the RTT's p99 is over this (with a unit: 50ms).
    #[arg(long, value_parser = quiver_flags::duration_with_unit)]
    max_rtt_p99: Option<Duration>,
    /// Fail when the server's tick p99 (its worst one-second window) is over
    /// this (with a unit: 10ms).
    #[arg(long, value_parser = quiver_flags::duration_with_unit)]
    max_tick_p99: Option<Duration>,
    /// No progress bar (logs and CI).
    #[arg(long)]
    quiet: bool,
    /// Under load, this many random UDP datagrams at the server's port and
    /// as many garbage datagrams inside a QUIC connection (loopback only).
    #[arg(long, default_value_t = 0)]
    attack_garbage: usize,
    /// Under load, this many connection attempts with a forged token.
    #[arg(long, default_value_t = 0)]
    attack_bad_tokens: usize,
    /// When after the start the attack begins (`5`, `5s`, at most 1h).
    #[arg(long, default_value = "5", value_parser = quiver_flags::duration)]
    attack_after: Duration,
    /// Run the K-th of N processes of one load (`2/4`): `--bots` each, with
    /// bot indices (names, minted client ids, seeds) from `(K - 1) * bots`;
    /// merge their reports with `report merge`.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    shard: Option<Shard>,
}

/// `--predict`: a scope, or none at all.
#[derive(Clone, Copy, Debug)]
struct Prediction(Option<PredictionScope>);

fn parse_scope(text: &str) -> Result<Prediction, String> {
    match text {
        "scene" => Ok(Prediction(Some(PredictionScope::Scene))),
        "players" => Ok(Prediction(Some(PredictionScope::Players))),
        "avatar" => Ok(Prediction(Some(PredictionScope::Avatar))),
        "none" => Ok(Prediction(None)),
        other => Err(format!(
            "unknown prediction scope `{other}` (expected avatar, players, scene or none)"
        )),
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum InputRateArg {
    Tick,
    Snapshot,
}

impl InputRateArg {
    fn rate(self) -> InputRate {
        match self {
            InputRateArg::Tick => InputRate::Tick,
            InputRateArg::Snapshot => InputRate::Snapshot,
        }
    }
}

fn check_count(what: &str, n: usize) -> Result<()> {
    if n == 0 || n > 20_000 {
        bail!("--{what} {n} is not in 1..=20000");
    }
    Ok(())
}

fn check_duration(what: &str, d: Duration) -> Result<Duration> {
    if d.is_zero() || d > Duration::from_secs(86_400) {
        bail!(
            "--{what} {} must be more than 0 and at most a day",
            humantime::format_duration(d)
        );
    }
    Ok(d)
}

/// A duration in milliseconds, for the gates.
fn millis(d: Duration) -> f64 {
    d.as_nanos() as f64 / 1e6
}

fn swarm_config(
    connect: &ConnectArgs,
    bots: usize,
    ramp: f64,
    duration: Duration,
) -> Result<SwarmConfig> {
    let (server, pin) = connect.target.resolve()?;
    if !(ramp.is_finite() && ramp >= 0.0) {
        bail!("--ramp {ramp} must be a non-negative number of bots per second");
    }
    Ok(SwarmConfig {
        server,
        pin,
        bots,
        ramp_per_s: ramp,
        duration,
        behaviour: connect.behaviour,
        seed: connect.seed,
        client: ClientOptions {
            prediction: connect.predict.0,
            replay_speed: quiver_client::core::replay_budget::BOT_REPLAY_SPEED,
            input_rate: connect.input_rate.rate(),
            ..ClientOptions::default()
        },
        token: connect.token.clone(),
        mint: match &connect.mint_tokens {
            Some(path) => {
                let bytes = std::fs::read(path)
                    .with_context(|| format!("--mint-tokens {}", path.display()))?;
                let secret = TokenSecret::new(bytes)
                    .with_context(|| format!("--mint-tokens {}", path.display()))?;
                let now = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .context("the system clock is before 1970")?
                    .as_secs();
                Some((secret, now))
            }
            None => None,
        },
        names: match &connect.name {
            Some(name) => Names::Exact(name.clone()),
            None => Names::Prefix(connect.name_prefix.clone()),
        },
        first_index: 0,
    })
}

fn write_report(path: &Option<PathBuf>, report: &Report) -> Result<()> {
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(report)?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
        println!("report: {}", path.display());
    }
    Ok(())
}

/// Shows live counts until every bot finished.
fn progress(live: Arc<Live>, bots: usize, quiet: bool) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(bots as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} finished  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let mut last = (Instant::now(), 0u64);
        loop {
            tokio::time::sleep(Duration::from_millis(500)).await;
            let snapshots = live.snapshots.load(Ordering::Relaxed);
            let rate = (snapshots - last.1) as f64 / last.0.elapsed().as_secs_f64().max(1e-3);
            last = (Instant::now(), snapshots);
            let finished = live.finished.load(Ordering::Relaxed);
            bar.set_position(finished);
            bar.set_message(format!(
                "connected {}  dropped {}  snapshots/s {:.0}  RTT {:.2} ms",
                live.connected.load(Ordering::Relaxed),
                live.dropped.load(Ordering::Relaxed),
                rate,
                live.rtt_us.load(Ordering::Relaxed) as f64 / 1e3,
            ));
            if finished as usize >= bots {
                bar.finish();
                return;
            }
        }
    })
}

async fn run(
    config: SwarmConfig,
    threads: usize,
    quiet: bool,
    attack: Option<(Duration, AttackConfig)>,
) -> Result<(Report, Option<AttackOutcome>)> {
    let live = Arc::new(Live::default());
    let bar = progress(live.clone(), config.bots, quiet);
    let started = Instant::now();
    let cpu_before = quiver_flags::process::cpu_seconds();
    let prediction = config
        .client
        .prediction
        .map_or("none", PredictionScope::name);
    let input_rate = config.client.input_rate.name();
    let attack = async move {
        match attack {
            Some((after, config)) => {
                tokio::time::sleep(after).await;
                Some(attack::run(config).await)
            }
            None => None,
        }
    };
    let (outcomes, attacked) = tokio::join!(swarm::run_threads(config, live, threads), attack);
    // Every bot is done (the counts may miss one that failed oddly): stop the bar.
    bar.abort();
    let _ = bar.await;
    let mut report = Report::from_outcomes(&outcomes?, started.elapsed().as_secs_f64());
    report.prediction = prediction.to_string();
    report.input_rate = input_rate.to_string();
    if let (Some(before), Some(after)) = (cpu_before, quiver_flags::process::cpu_seconds()) {
        report.set_own_cpu(after - before);
    }
    let attacked = attacked.transpose().context("the attack")?;
    Ok((report, attacked))
}

fn describe_attack(a: &AttackOutcome) -> String {
    format!(
        "attack: {} UDP garbage, {} QUIC garbage datagrams, {} bad-token attempts: {} refused, {} admitted ({})",
        a.udp_sent,
        a.quic_garbage_sent,
        a.bad_token_attempts,
        a.bad_token_refused,
        a.bad_token_admitted,
        a.reasons.join("; ")
    )
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli.log.init("warn");
    match run_cli(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {}", console::error_line(error.as_ref()));
            if console::backtrace_asked() {
                eprintln!("{}", error.backtrace());
            }
            ExitCode::FAILURE
        }
    }
}

/// Runs the command; the exit code for a finished run (a broken gate fails).
fn run_cli(cli: Cli) -> Result<ExitCode> {
    let threads = match cli.threads {
        Some(0) => bail!("--threads 0: give at least 1"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    // The bots' threads are the swarm's own (`swarm::run_threads`); this
    // one runs the progress display, an attack, and the commands' requests.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    match cli.command {
        Command::Bot(args) => {
            check_count("count", args.count)?;
            let duration = check_duration("duration", args.duration)?;
            let config = swarm_config(&args.connect, args.count, 0.0, duration)?;
            let (report, _) = runtime.block_on(run(config, threads, true, None))?;
            if report.connected == 0
                && let Some(first) = report.first_errors.first()
            {
                bail!("{first}");
            }
            print!("{}", report.table());
            write_report(&args.connect.report, &report)?;
            if report.connected < report.bots {
                bail!(
                    "{} of {} bots did not connect",
                    report.bots - report.connected,
                    report.bots
                );
            }
        }
        Command::Load(args) => {
            check_count("bots", args.bots)?;
            let duration = check_duration("duration", args.duration)?;
            let mut config = swarm_config(&args.connect, args.bots, args.ramp, duration)?;
            if let Some(shard) = args.shard {
                config.first_index = (shard.k - 1) * args.bots;
            }
            let attack = (args.attack_garbage > 0 || args.attack_bad_tokens > 0).then(|| {
                (
                    args.attack_after.min(Duration::from_secs(3600)),
                    AttackConfig {
                        server: config.server,
                        pin: config.pin.clone(),
                        udp_garbage: args.attack_garbage,
                        quic_garbage: args.attack_garbage,
                        bad_token_attempts: args.attack_bad_tokens,
                        bad_token: "forged-token".into(),
                        seed: args.connect.seed ^ 0xBAD,
                    },
                )
            });
            let (mut report, attacked) =
                runtime.block_on(run(config, threads, args.quiet, attack))?;
            if let Some(shard) = args.shard {
                report.shards = vec![format!("{}/{}", shard.k, shard.n)];
            }
            if let Some(a) = &attacked {
                println!("{}", describe_attack(a));
                report.attack = Some(swarm::report::AttackSummary::from(a));
            }
            print!("{}", report.table());
            write_report(&args.connect.report, &report)?;
            let gates = Thresholds {
                max_loss: args.max_loss,
                max_rtt_p99_ms: args.max_rtt_p99.map(millis),
                max_server_tick_p99_ms: args.max_tick_p99.map(millis),
            };
            let broken = gates.violations(&report);
            if !broken.is_empty() {
                for b in &broken {
                    eprintln!("FAIL: {b}");
                }
                return Ok(ExitCode::FAILURE);
            }
            println!("PASS");
        }
        Command::Admin(args) => {
            let (addr, pin) = args.target.resolve()?;
            let mut options = ConnectOptions::new(addr, pin, &args.name);
            options.token = Some(admin_token(&args.admin_token_file)?);
            let command = args.command.command();
            let answer =
                runtime.block_on(admin::request(options, command, Duration::from_secs(10)))?;
            println!("{answer}");
        }
        Command::Report(ReportVerb::Merge { reports, report }) => {
            let mut parts = Vec::with_capacity(reports.len());
            for path in &reports {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                let part: Report = serde_json::from_str(&text)
                    .with_context(|| format!("{} is not a load report", path.display()))?;
                parts.push(part);
            }
            let merged = Report::merge(&parts).context("no reports to merge")?;
            print!("{}", merged.table());
            write_report(&report, &merged)?;
        }
        Command::Attack(args) => {
            let config = AttackConfig {
                server: args.server,
                pin: CertPin::from_hex(&args.cert_sha256).context("--cert-sha256")?,
                udp_garbage: args.garbage,
                quic_garbage: args.garbage,
                bad_token_attempts: args.bad_tokens,
                bad_token: "forged-token".into(),
                seed: args.seed,
            };
            let after = if args.after.is_zero() {
                Duration::ZERO
            } else {
                check_duration("after", args.after)?
            };
            let outcome = runtime.block_on(async move {
                tokio::time::sleep(after).await;
                attack::run(config).await
            })?;
            println!("{}", describe_attack(&outcome));
            if outcome.bad_token_admitted > 0 {
                bail!(
                    "{} connections with a forged token were admitted",
                    outcome.bad_token_admitted
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_is_k_of_n_counted_from_one() {
        assert_eq!(parse_shard("2/4"), Ok(Shard { k: 2, n: 4 }));
        assert_eq!(parse_shard("1/1"), Ok(Shard { k: 1, n: 1 }));
        for bad in ["0/4", "5/4", "2", "a/b", "2/"] {
            let e = parse_shard(bad).expect_err(bad);
            assert!(e.contains(bad), "{e}");
        }
    }
}
