//! `quiver-server`: the authoritative server and its offline tools.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use quiver_server::simulate::{self, SimulateArgs};
use tracing_subscriber::EnvFilter;

#[derive(Debug, Parser)]
#[command(name = "quiver-server", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scene headless for N steps and write every particle's position as CSV.
    Simulate(SimulateArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let result = match &cli.command {
        Command::Simulate(args) => run_simulate(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // One line: every context, then the cause (the scene, field and reason).
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    let simulation = simulate::prepare(args)?;
    let out = &args.out;
    let file = File::create(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut csv = BufWriter::new(file);
    let summary = simulation.run(&mut csv)?;
    csv.flush()
        .with_context(|| format!("cannot write {}", out.display()))?;
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{summary}")?;
    writeln!(stdout, "csv: {}", out.display())?;
    Ok(())
}
