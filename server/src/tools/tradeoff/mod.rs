//! `quiver-server tradeoff SCENE`: what each knob costs and buys, measured on
//! the user's own scene.
//!
//! Every combination of the grid ([`grid`]) runs for `--seconds` simulated
//! seconds; its cost is the median wall time of `--runs` timing runs
//! ([`measure`]), its accuracy the distance from a reference run of the same
//! scene at a very small step with many iterations ([`reference`]), averaged
//! over the time the scene can be predicted at all ([`horizon`]: a nudged
//! reference), plus the largest stretch, the deepest penetration, the energy
//! drift and whether it went unstable ([`metrics`]; a passive scene gaining
//! energy is unstable). The reference at twice its step gives the
//! reference's own error: settings closer than that are `unresolved` and never
//! chosen. Each setting also steps a spinning box and a 60° pendulum of the
//! tool's own ([`retention`]). The rows ([`sweep`]) go to a table and CSV
//! ([`table`]) and a log–log picture with the Pareto front ([`pareto`],
//! [`plot`]); `--dt-shift` adds the dt-change experiment ([`dt_shift`]).

pub mod dt_shift;
pub mod grid;
pub mod horizon;
pub mod measure;
pub mod metrics;
pub mod pareto;
pub mod plot;
pub mod reference;
pub mod retention;
pub mod sweep;
pub mod table;

use std::io::{self, Write};
use std::path::PathBuf;

use anyhow::Context;
use quiver_physics::SolverKind;
use quiver_scene::{Scene, library};

use dt_shift::{ShiftPlan, ShiftRow};
use grid::Grid;
use pareto::{ErrorMetric, Targets};
use reference::{ReferenceCache, ReferenceCheck, ReferenceConfig};
use sweep::{Row, SweepConfig};

/// A step change `FROM:TO` for `--dt-shift`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtPair {
    pub from: f64,
    pub to: f64,
}

fn parse_dt_pair(text: &str) -> Result<DtPair, String> {
    grid::parse_dt_pair(text).map(|(from, to)| DtPair { from, to })
}

#[derive(Clone, Debug, clap::Args)]
pub struct TradeoffArgs {
    /// A built-in scene or the path of a scene file (as for `simulate`).
    pub scene: String,
    /// Steps to try, comma separated: seconds (0.01) or tick rates (60hz).
    #[arg(long, value_delimiter = ',', value_parser = grid::parse_dt,
          default_values = ["30hz", "60hz", "120hz", "240hz"])]
    pub dt: Vec<f64>,
    /// Constraint iterations per substep to try.
    #[arg(long, value_delimiter = ',', value_parser = grid::parse_count,
          default_values_t = [1, 2, 4, 8, 16, 32])]
    pub iterations: Vec<u32>,
    /// Substeps per step to try.
    #[arg(long, value_delimiter = ',', value_parser = grid::parse_count,
          default_values_t = [1, 2, 4, 8])]
    pub substeps: Vec<u32>,
    /// Solvers to try: gauss-seidel (gs), jacobi.
    #[arg(long, value_delimiter = ',', value_parser = grid::parse_solver,
          default_values = ["gauss-seidel", "jacobi"])]
    pub solver: Vec<SolverKind>,
    /// Tolerances to try (m): iterations stop below it; 0 runs them all.
    #[arg(long, value_delimiter = ',', value_parser = grid::parse_length,
          default_values = ["0"])]
    pub tolerance: Vec<f64>,
    /// Simulated time per run (`10`, `10s`, `500ms`).
    #[arg(long, default_value = "10", value_parser = quiver_flags::seconds)]
    pub seconds: f64,
    /// Timing runs per setting; the median is reported.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..100))]
    pub runs: u64,
    /// The reference's largest step (seconds or a rate); default: a quarter of
    /// the smallest substep of the grid.
    #[arg(long, value_parser = grid::parse_dt)]
    pub reference_dt: Option<f64>,
    /// The reference's iterations; default: 4 × the grid's largest, at least 64.
    #[arg(long)]
    pub reference_iterations: Option<u32>,
    /// The error of the Pareto front and the picture.
    #[arg(long, value_enum, default_value_t = ErrorMetric::Position)]
    pub metric: ErrorMetric,
    /// Name the cheapest resolved setting whose RMS position error over the
    /// horizon is at most this (1cm, 5mm, 0.01).
    #[arg(long, value_parser = grid::parse_length)]
    pub target_error: Option<f64>,
    /// Name the cheapest setting whose largest stretch is at most this (1%, 0.5%).
    #[arg(long, value_parser = quiver_flags::percent)]
    pub target_stretch: Option<f64>,
    /// Write the rows as CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Draw the picture (SVG) here.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Also measure a change of step half-way, FROM:TO (e.g. 60hz:30hz), with
    /// and without the dt-change correction.
    #[arg(long, value_parser = parse_dt_pair)]
    pub dt_shift: Option<DtPair>,
}

/// Everything the tool found.
#[derive(Debug)]
pub struct Report {
    pub scene: String,
    pub particles: usize,
    pub seconds: f64,
    pub reference: ReferenceConfig,
    /// `(setting, wall seconds, energy drift J/s)` of each reference run.
    pub references: Vec<(grid::Setting, f64, f64)>,
    /// The horizon and the reference's own error.
    pub check: ReferenceCheck,
    /// Seconds between the position samples errors are averaged over.
    pub period: f64,
    pub metric: ErrorMetric,
    pub rows: Vec<Row>,
    pub targets: Targets,
    pub chosen: Option<usize>,
    pub shift: Option<(ShiftPlan, Vec<ShiftRow>)>,
}

impl TradeoffArgs {
    pub fn grid(&self) -> Grid {
        Grid {
            dts: self.dt.clone(),
            substeps: self.substeps.clone(),
            iterations: self.iterations.clone(),
            solvers: self.solver.clone(),
            tolerances: self.tolerance.clone(),
        }
    }

    pub fn reference_config(&self) -> ReferenceConfig {
        let grid = self.grid();
        let largest = grid.iterations.iter().copied().max().unwrap_or(1);
        ReferenceConfig {
            dt: self
                .reference_dt
                .unwrap_or_else(|| (grid.smallest_substep_dt() / 4.0).max(1e-6)),
            iterations: self
                .reference_iterations
                .unwrap_or_else(|| largest.saturating_mul(4).max(64)),
        }
    }
}

/// Loads the scene, runs the sweep (and the dt-shift experiment when asked).
pub fn run(args: &TradeoffArgs) -> anyhow::Result<Report> {
    if !(args.seconds > 0.0) || !args.seconds.is_finite() {
        anyhow::bail!("--seconds must be positive, got {}", args.seconds);
    }
    for (flag, empty) in [
        ("--dt", args.dt.is_empty()),
        ("--iterations", args.iterations.is_empty()),
        ("--substeps", args.substeps.is_empty()),
        ("--solver", args.solver.is_empty()),
        ("--tolerance", args.tolerance.is_empty()),
    ] {
        if empty {
            anyhow::bail!("{flag} needs at least one value");
        }
    }
    let scene = library::load_scene(&args.scene).context("cannot load the scene")?;
    let reference = args.reference_config();
    let settings = args.grid().settings();
    let config = SweepConfig {
        seconds: args.seconds,
        runs: args.runs as usize,
    };
    // Every setting lands on the coarsest step's ticks (exactly when the
    // steps divide it), so errors are averaged at instants all runs reach.
    let period = args.dt.iter().copied().fold(0.0, f64::max);
    let mut cache = ReferenceCache::new(&scene, reference, period);
    let end = settings
        .iter()
        .map(|s| s.steps_for(args.seconds) as f64 * s.dt)
        .fold(0.0, f64::max);
    let check = cache.check(end)?;
    let mut rows = sweep::sweep(&scene, &settings, &config, &mut cache, &check)?;
    pareto::mark_front(&mut rows, args.metric);
    let targets = Targets {
        position: args.target_error,
        stretch: args.target_stretch,
    };
    let chosen = targets
        .any()
        .then(|| pareto::cheapest_meeting(&rows, &targets))
        .flatten();
    let references = cache
        .made()
        .map(|r| (r.setting, r.wall.as_secs_f64(), r.trajectory.energy_drift()))
        .collect();
    let shift = match args.dt_shift {
        Some(pair) => {
            let plan = ShiftPlan::new(pair.from, pair.to, args.seconds);
            Some((plan, dt_shift::run(&scene, &plan, &reference)?))
        }
        None => None,
    };
    Ok(Report {
        scene: scene_label(&scene),
        particles: scene.build().map(|w| w.particle_count()).unwrap_or(0),
        seconds: args.seconds,
        reference,
        references,
        check,
        period,
        metric: args.metric,
        rows,
        targets,
        chosen,
        shift,
    })
}

fn scene_label(scene: &Scene) -> String {
    scene.name().unwrap_or(scene.source()).to_owned()
}

impl Report {
    /// The table and the findings, as printed on stdout.
    pub fn write_text(&self, out: &mut impl Write) -> io::Result<()> {
        writeln!(
            out,
            "scene: {} ({} particles), {} s simulated per run",
            self.scene, self.particles, self.seconds
        )?;
        for (setting, wall, drift) in &self.references {
            writeln!(
                out,
                "reference: dt {:.3e} s, 1 substep, {} Gauss-Seidel iterations ({:.1} s wall, energy drift {:+.4} J/s)",
                setting.dt, setting.iterations, wall, drift
            )?;
        }
        let c = &self.check;
        let h = &c.horizon;
        let growth = match h.e_folding {
            Some(tau) => format!("grows with an e-folding time of {tau:.3} s"),
            None => "does not grow measurably".to_owned(),
        };
        let until = if h.reached {
            format!(
                "horizon {:.2} s (the nudge reached {:.1e} m, {:.0e} of the scene's {:.2} m)",
                h.time,
                h.threshold,
                horizon::HORIZON_FRACTION,
                c.size
            )
        } else {
            format!(
                "horizon: the whole run, {:.2} s (the nudge stayed below {:.1e} m, {:.0e} of the scene's {:.2} m)",
                h.time,
                h.threshold,
                horizon::HORIZON_FRACTION,
                c.size
            )
        };
        writeln!(
            out,
            "predictability: a {:.0e} m nudge {growth}; {until}",
            horizon::NUDGE
        )?;
        writeln!(
            out,
            "errors: RMS distance from the reference averaged every {:.4} s over the horizon",
            self.period
        )?;
        writeln!(
            out,
            "reference's own error: {:.3e} m (the reference at {} Hz, averaged over the horizon; {:.3e} m RMS apart at the end); closer settings are unresolved",
            c.own_error,
            grid::format_hz(c.coarse.dt),
            c.end_distance.0
        )?;
        table::write_table(out, &self.rows, self.chosen)?;
        let unstable = self.rows.iter().filter(|r| !r.is_stable()).count();
        let unresolved = self.rows.iter().filter(|r| r.unresolved).count();
        writeln!(
            out,
            "* Pareto front ({:?} error against cost); {} of {} settings unstable, {} unresolved",
            self.metric,
            unstable,
            self.rows.len(),
            unresolved
        )?;
        writeln!(
            out,
            "spin: a free box's angular momentum kept after {} s; swing: a 60° pendulum's amplitude kept after {} s",
            retention::SPIN_SECONDS,
            retention::SWING_SECONDS
        )?;
        if self.targets.any() {
            let mut wanted = Vec::new();
            if let Some(t) = self.targets.position {
                wanted.push(format!("error <= {t} m"));
            }
            if let Some(t) = self.targets.stretch {
                wanted.push(format!("stretch <= {}%", t * 100.0));
            }
            match self.chosen {
                Some(i) => writeln!(
                    out,
                    "< cheapest setting with {}: {} ({:.3} ms per simulated second)",
                    wanted.join(" and "),
                    self.rows[i].setting,
                    self.rows[i].cost * 1e3
                )?,
                None => writeln!(out, "no setting reaches {}", wanted.join(" and "))?,
            }
            let hidden = pareto::unresolved_meeting(&self.rows, &self.targets);
            if hidden > 0 {
                writeln!(
                    out,
                    "  ({hidden} unresolved settings meet it too: their error is below the reference's own, so none is named)"
                )?;
            }
        }
        if let Some((plan, rows)) = &self.shift {
            writeln!(out)?;
            dt_shift::write_table(out, plan, rows)?;
        }
        Ok(())
    }

    pub fn svg(&self) -> anyhow::Result<String> {
        let title = format!(
            "{}: error against cost, {} s simulated",
            self.scene, self.seconds
        );
        let floor = (self.metric == ErrorMetric::Position).then_some(self.check.own_error);
        plot::svg(&title, &self.rows, self.metric, self.chosen, floor)
    }
}
