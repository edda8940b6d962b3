//! `quiver-server`: the authoritative server (`serve`, the default), its
//! helpers (`token`, `state-dump`) and its offline tools (`simulate`,
//! `tradeoff`). A thin dispatcher: each command is a library function.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use quiver_flags::console::{self, LogArgs};
use quiver_protocol::fingerprint;
use quiver_server::cli::serve::{self, ServeArgs, ServeSettings};
use quiver_server::cli::token::{self, TokenArgs};
use quiver_server::cli::view::{self, ViewArgs};
use quiver_server::cli::{secrets, state_file};
use quiver_server::net::agones::Agones;
use quiver_server::net::commands;
use quiver_server::tools::simulate::{self, SimulateArgs};
use quiver_server::tools::tradeoff::{self, TradeoffArgs};
use tokio::sync::mpsc;

#[derive(Debug, Parser)]
#[command(
    name = "quiver-server",
    version,
    about,
    args_conflicts_with_subcommands = true,
    after_help = "With no command, `serve` runs with the options above.\n\
                  Standard input takes commands while serving: tick-rate HZ | kick ID [REASON] | players | status | quit"
)]
struct Cli {
    #[command(flatten)]
    log: LogArgs,
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the dedicated server over QUIC (the default command).
    Serve(ServeArgs),
    /// Run a scene headless for N steps and write every particle's position as CSV.
    Simulate(SimulateArgs),
    /// Print a connect token for a server run with `--auth-secret-file`.
    Token(TokenArgs),
    /// Print a --state-file: tick, tick rate, digest, every particle's motion.
    StateDump {
        /// The state file
        file: std::path::PathBuf,
    },
    /// Sweep dt, substeps, iterations, solver and tolerance on a scene: cost against accuracy.
    Tradeoff(TradeoffArgs),
    /// Replay a recording, a CSV or a scene in the viewer page, or take its picture.
    View(ViewArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli.log.init("info");
    let result = match &cli.command {
        Some(Command::Simulate(args)) => run_simulate(args),
        Some(Command::Serve(args)) => run_serve(args),
        Some(Command::Token(args)) => run_token(args),
        Some(Command::StateDump { file }) => run_state_dump(file),
        Some(Command::Tradeoff(args)) => run_tradeoff(args),
        Some(Command::View(args)) => run_view(args),
        None => run_serve(&cli.serve),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: every context, then the cause (the scene, field and reason).
            eprintln!("error: {}", console::error_line(error.as_ref()));
            if console::backtrace_asked() {
                eprintln!("{}", error.backtrace());
            }
            ExitCode::FAILURE
        }
    }
}

fn run_serve(args: &ServeArgs) -> anyhow::Result<()> {
    let settings = ServeSettings::resolve(args)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async {
        let shutdown = shutdown_signal()?;
        let serve::Started {
            server,
            identity,
            resumed,
            http,
        } = serve::start(&settings)?;
        let agones = match settings.agones {
            true => Some(Agones::connect(settings.agones_timeout).await?),
            false => None,
        };
        let addr = server.local_addr()?;
        let hex = fingerprint::to_hex(&server.fingerprint());
        let cert = identity.cert_path.display();
        if identity.created {
            tracing::info!("made a new self-signed certificate: {cert}");
        }
        tracing::info!(
            scene = settings.scene,
            tick_hz = settings.tick_hz,
            snapshot_hz = settings.snapshot_hz,
            max_clients = server.max_clients(),
            "serving on {addr}"
        );
        let max_clients = server.max_clients();
        let (stop_http, http_stopped) = tokio::sync::oneshot::channel::<()>();
        let http_addr = http.as_ref().map(|endpoint| endpoint.local_addr());
        let http = match http {
            Some(endpoint) => Some(endpoint.spawn(async {
                let _ = http_stopped.await;
            })?),
            None => None,
        };
        let (requests, commands_rx) = mpsc::channel(16);
        commands::spawn_stdin_reader(requests).context("cannot read standard input")?;
        let telemetry = server.telemetry();
        let exit_when_empty = settings.exit_when_empty;
        let emptied = telemetry.clone();
        let shutdown = async move {
            match exit_when_empty {
                Some(empty) => tokio::select! {
                    () = shutdown => {}
                    () = emptied.emptied(empty) => {
                        tracing::info!("no players for {} s: the match is over", empty.as_secs_f64());
                    }
                },
                None => shutdown.await,
            }
        };
        let run = server.run(commands_rx, shutdown);
        tokio::pin!(run);
        // `listening:` is said once the tick loop has published its first
        // tick: from then on /healthz and /readyz say 200, so whoever waits
        // for the line (a person, a test, Agones) meets a server that is up.
        let mut published = telemetry.subscribe();
        tokio::select! {
            summary = &mut run => {
                tracing::info!(ticks = summary.ticks, "stopped before the first tick");
                return Ok(());
            }
            first = published.wait_for(|p| p.accepting) => {
                first.context("the tick loop ended before its first tick")?;
            }
        }
        drop(published);
        let mut stdout = std::io::stdout().lock();
        if settings.is_open_to_the_network() {
            tracing::warn!("--insecure-open: anyone who reaches {addr} may join");
            writeln!(
                stdout,
                "warning: open server: anyone who reaches {addr} may join (no --auth-secret-file)"
            )?;
        }
        writeln!(stdout, "listening: {addr}")?;
        writeln!(stdout, "certificate: {cert}")?;
        writeln!(stdout, "cert-sha256: {hex}")?;
        if let Some(http_addr) = http_addr {
            writeln!(stdout, "http: {http_addr}")?;
            writeln!(stdout, "view: http://{http_addr}/")?;
        }
        if let Some(r) = &resumed {
            writeln!(
                stdout,
                "resumed: tick {} state-sha256 {}",
                r.tick, r.state_sha256
            )?;
        }
        drop(stdout);
        let agones = match agones {
            Some(mut agones) => {
                agones
                    .ready(&settings.scene, settings.tick_hz, max_clients)
                    .await?;
                tracing::info!("Agones: ready");
                Some(agones.spawn(telemetry.clone()))
            }
            None => None,
        };
        let summary = run.await;
        if let Some(agones) = agones {
            match agones.shutdown().await {
                Ok(()) => tracing::info!("Agones: shutdown"),
                Err(e) => tracing::error!("{e}"),
            }
        }
        drop(stop_http);
        if let Some(http) = http {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(2), http).await;
        }
        tracing::info!(
            ticks = summary.ticks,
            joins = summary.joins,
            snapshot_datagrams = summary.snapshot_datagrams,
            tick_ms_p50 = summary.tick_ms_p50,
            tick_ms_p99 = summary.tick_ms_p99,
            "stopped"
        );
        Ok(())
    })
}

/// Ctrl-C, or SIGTERM on Unix. The handlers are installed when this is
/// called, not when the future is first polled: a signal that arrives right
/// after the server says it is listening must still shut it down cleanly.
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut interrupt = signal(SignalKind::interrupt()).context("cannot handle SIGINT")?;
        let mut terminate = signal(SignalKind::terminate()).context("cannot handle SIGTERM")?;
        Ok(async move {
            tokio::select! {
                _ = interrupt.recv() => {}
                _ = terminate.recv() => {}
            }
        })
    }
    #[cfg(not(unix))]
    {
        Ok(async {
            if tokio::signal::ctrl_c().await.is_err() {
                std::future::pending::<()>().await;
            }
        })
    }
}

fn run_token(args: &TokenArgs) -> anyhow::Result<()> {
    let secret = secrets::load_secret(&args.secret_file)?;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .context("the system clock is before 1970")?
        .as_secs();
    let mut nonce = [0u8; 16];
    getrandom::fill(&mut nonce).map_err(|e| anyhow::anyhow!("no random bytes: {e}"))?;
    let token = token::issue_token(args, &secret, now, nonce)?;
    println!("{token}");
    Ok(())
}

fn run_state_dump(path: &std::path::Path) -> anyhow::Result<()> {
    let state =
        state_file::load(path)?.with_context(|| format!("{} does not exist", path.display()))?;
    let mut stdout = BufWriter::new(std::io::stdout().lock());
    state_file::dump(&state, &mut stdout)?;
    stdout.flush()?;
    Ok(())
}

fn run_simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    let simulation = simulate::prepare(args)?;
    let create = |path: &std::path::Path| -> anyhow::Result<BufWriter<File>> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(BufWriter::new(file))
    };
    let mut csv = args.out.as_deref().map(create).transpose()?;
    let mut record = args.record.as_deref().map(create).transpose()?;
    let summary = simulation.run_to(
        csv.as_mut().map(|w| w as &mut dyn Write),
        record.as_mut().map(|w| w as &mut dyn Write),
    )?;
    let outputs = [(csv, &args.out, "csv"), (record, &args.record, "recording")];
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{summary}")?;
    for (writer, path, what) in outputs {
        if let (Some(mut writer), Some(path)) = (writer, path) {
            writer
                .flush()
                .with_context(|| format!("cannot write {}", path.display()))?;
            writeln!(stdout, "{what}: {}", path.display())?;
        }
    }
    Ok(())
}

fn run_tradeoff(args: &TradeoffArgs) -> anyhow::Result<()> {
    let report = tradeoff::run(args)?;
    let mut stdout = std::io::stdout().lock();
    report.write_text(&mut stdout)?;
    if let Some(path) = &args.csv {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut csv = BufWriter::new(file);
        tradeoff::table::write_csv(&mut csv, &report.rows)
            .and_then(|()| csv.flush())
            .with_context(|| format!("cannot write {}", path.display()))?;
        writeln!(stdout, "csv: {}", path.display())?;
    }
    if let Some(path) = &args.svg {
        std::fs::write(path, report.svg()?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        writeln!(stdout, "svg: {}", path.display())?;
    }
    Ok(())
}

fn run_view(args: &ViewArgs) -> anyhow::Result<()> {
    let (recording, world) = view::load(args)?;
    let replay = quiver_view::Replay::new(&recording, &world);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let viewed = runtime.block_on(async {
        let shutdown = shutdown_signal()?;
        view::serve(args, replay, shutdown).await
    })?;
    if let view::Viewed::Picture { path, at } = viewed {
        println!(
            "screenshot: {} ({} at {at:.2} s)",
            path.display(),
            recording.scene_name
        );
    }
    Ok(())
}
