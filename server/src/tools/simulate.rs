//! `quiver-server simulate`: run a scene headless for a number of steps and
//! write every particle's position as CSV (`step,time,particle,x,y,z`), or
//! as a compact recording for the viewer (`--record run.qrec`,
//! [`quiver_view::recording`]), or both.

use std::fmt;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_physics::{SolverKind, World};
use quiver_scene::{Scene, library};

use quiver_view::recording::RecordingWriter;

use super::schedule::DtSchedule;

/// The CSV header, exactly.
pub const CSV_HEADER: &str = "step,time,particle,x,y,z";

#[derive(Clone, Debug, clap::Args)]
pub struct SimulateArgs {
    #[arg(help = scene_help())]
    pub scene: String,
    /// Steps to run.
    #[arg(long)]
    pub steps: u64,
    /// Step in seconds (overrides the scene's `world.dt`).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Constraint iterations per substep (overrides `world.iterations`).
    #[arg(long)]
    pub iterations: Option<u32>,
    /// Substeps per step (overrides `world.substeps`).
    #[arg(long)]
    pub substeps: Option<u32>,
    /// `gauss-seidel` or `jacobi` (overrides `world.solver`).
    #[arg(long, value_parser = parse_solver)]
    pub solver: Option<SolverKind>,
    /// Write every K-th step (step 0, the initial state, is always written).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Changes of dt, `STEP:DT,...`: each applies once STEP steps have run
    /// (an entry at 0 before the first step), e.g. `0:0.016667,300:0.05`.
    #[arg(long)]
    pub dt_schedule: Option<DtSchedule>,
    /// The CSV file to write.
    #[arg(long, required_unless_present = "record")]
    pub out: Option<PathBuf>,
    /// A recording to write for `quiver-server view` (.qrec): the scene and
    /// every written step's movable particles, compact.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
}

fn scene_help() -> String {
    let names: Vec<&str> = library::names().collect();
    format!(
        "A built-in scene ({}) or the path of a scene file (see docs/scenes.md)",
        names.join(", ")
    )
}

fn parse_solver(text: &str) -> Result<SolverKind, String> {
    match text {
        "gauss-seidel" => Ok(SolverKind::GaussSeidel),
        "jacobi" => Ok(SolverKind::Jacobi),
        other => Err(format!(
            "unknown solver `{other}`: expected gauss-seidel or jacobi"
        )),
    }
}

/// What a run did, printed to stdout when it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub scene: String,
    pub particles: usize,
    pub constraints: usize,
    pub springs: usize,
    pub steps: u64,
    pub simulated_time: f64,
    /// The whole run, CSV writing included.
    pub wall: Duration,
    /// Time inside `World::step` alone.
    pub stepping: Duration,
    /// CSV rows written, the header excluded.
    pub rows: u64,
    /// `World::max_violation` after the last step (m).
    pub final_violation: f64,
    /// The largest `StepReport::max_violation` of any step (m).
    pub largest_step_violation: f64,
}

impl Summary {
    /// Steps per second of stepping time (CSV writing excluded).
    pub fn steps_per_second(&self) -> f64 {
        let secs = self.stepping.as_secs_f64();
        if secs > 0.0 {
            self.steps as f64 / secs
        } else {
            0.0
        }
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "scene: {} ({} particles, {} constraints, {} springs)",
            self.scene, self.particles, self.constraints, self.springs
        )?;
        writeln!(f, "steps: {}", self.steps)?;
        writeln!(f, "simulated time: {:.6} s", self.simulated_time)?;
        writeln!(
            f,
            "wall time: {:.6} s (stepping {:.6} s)",
            self.wall.as_secs_f64(),
            self.stepping.as_secs_f64()
        )?;
        writeln!(f, "steps/s: {:.0}", self.steps_per_second())?;
        writeln!(f, "max violation at end: {:.3e} m", self.final_violation)?;
        writeln!(
            f,
            "largest step max_violation: {:.3e} m",
            self.largest_step_violation
        )?;
        writeln!(f, "rows: {}", self.rows)
    }
}

/// A loaded scene with the flags applied, ready to run: loading comes first
/// so that a bad scene or flag is refused before any output file is created.
#[derive(Debug)]
pub struct Simulation {
    scene: Scene,
    world: World,
    steps: u64,
    every: u64,
    schedule: DtSchedule,
    start: Instant,
}

/// Loads the scene and applies the flags.
pub fn prepare(args: &SimulateArgs) -> anyhow::Result<Simulation> {
    let start = Instant::now();
    let scene = stepped(
        library::load_scene(&args.scene).context("cannot load the scene")?,
        args,
    )?;
    let world = scene.build().context("cannot build the scene")?;
    Ok(Simulation {
        scene,
        world,
        steps: args.steps,
        every: args.every,
        schedule: args.dt_schedule.clone().unwrap_or_default(),
        start,
    })
}

/// [`prepare`] then [`Simulation::run`].
pub fn run(args: &SimulateArgs, csv: &mut impl Write) -> anyhow::Result<Summary> {
    prepare(args)?.run(csv)
}

impl Simulation {
    /// Runs the steps and writes the CSV to `csv` (the caller buffers and flushes it).
    pub fn run(self, csv: &mut impl Write) -> anyhow::Result<Summary> {
        self.run_to(Some(csv), None)
    }

    /// Runs the steps, writing the CSV to `csv` and the recording to
    /// `record` (either may be left out; the caller buffers and flushes).
    pub fn run_to(
        mut self,
        mut csv: Option<&mut dyn Write>,
        record: Option<&mut dyn Write>,
    ) -> anyhow::Result<Summary> {
        let source = self.scene.source().to_owned();
        let text = library::builtin(&source)
            .map(str::to_owned)
            .or_else(|| std::fs::read_to_string(&source).ok())
            .unwrap_or_default();
        let mut recorder = match record {
            Some(out) => Some(RecordingWriter::new(out, &source, &text)?),
            None => None,
        };
        let world = &mut self.world;
        tracing::info!(
            scene = self.scene.source(),
            particles = world.particle_count(),
            steps = self.steps,
            dt = world.dt(),
            "simulating"
        );
        let mut rows = 0;
        if let Some(csv) = csv.as_mut() {
            writeln!(csv, "{CSV_HEADER}").context("cannot write the CSV")?;
            rows += write_state(csv, world)?;
        }
        if let Some(r) = recorder.as_mut() {
            r.push(world.step_count(), world)?;
        }
        let mut stepping = Duration::ZERO;
        let mut largest_step_violation = 0.0f64;
        for done in 0..self.steps {
            if let Some(dt) = self.schedule.at(done) {
                world
                    .set_dt(dt)
                    .with_context(|| format!("--dt-schedule at step {done}"))?;
                tracing::debug!(step = done, dt, "dt changed");
            }
            let before = Instant::now();
            let report = world.step();
            stepping += before.elapsed();
            largest_step_violation = largest_step_violation.max(report.max_violation);
            if (done + 1) % self.every == 0 {
                if let Some(csv) = csv.as_mut() {
                    rows += write_state(csv, world)?;
                }
                if let Some(r) = recorder.as_mut() {
                    r.push(world.step_count(), world)?;
                }
            }
        }
        if let Some(&(step, _)) = self.schedule.entries().last()
            && step >= self.steps
        {
            tracing::warn!(
                step,
                steps = self.steps,
                "a --dt-schedule entry is at or after the last step and was not used"
            );
        }
        Ok(Summary {
            scene: self.scene.source().to_owned(),
            particles: world.particle_count(),
            constraints: self.scene.constraints().len(),
            springs: self.scene.springs().len(),
            steps: world.step_count(),
            simulated_time: world.time(),
            wall: self.start.elapsed(),
            stepping,
            rows,
            final_violation: world.max_violation(),
            largest_step_violation,
        })
    }
}

/// The scene with `--iterations`, `--substeps`, `--solver` and `--dt`, each
/// refused by name. The world is then built at that step, so every
/// particle's starting history is made for it: changing the step of a built
/// world would run it through the dt-change correction before its first step.
fn stepped(scene: Scene, args: &SimulateArgs) -> anyhow::Result<Scene> {
    let mut solver = scene.settings().solver;
    let dt = args.dt.unwrap_or(scene.dt());
    if let Some(iterations) = args.iterations {
        solver.iterations = iterations;
        solver
            .validate()
            .with_context(|| format!("invalid --iterations {iterations}"))?;
    }
    if let Some(substeps) = args.substeps {
        solver.substeps = substeps;
        solver
            .validate()
            .with_context(|| format!("invalid --substeps {substeps}"))?;
    }
    if let Some(kind) = args.solver {
        solver.solver = kind;
    }
    scene
        .with_stepping(solver, dt)
        .with_context(|| format!("invalid --dt {dt}"))
}

/// One row per particle at the world's current step; returns the rows written.
/// `{}` prints the shortest text that parses back to the same f64.
fn write_state(csv: &mut (impl Write + ?Sized), world: &World) -> anyhow::Result<u64> {
    let (step, time) = (world.step_count(), world.time());
    for (i, p) in world.particles().positions().iter().enumerate() {
        writeln!(csv, "{step},{time},{i},{},{},{}", p.x, p.y, p.z)
            .context("cannot write the CSV")?;
    }
    Ok(world.particle_count() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(scene: &str, steps: u64) -> SimulateArgs {
        SimulateArgs {
            scene: scene.to_owned(),
            steps,
            dt: None,
            iterations: None,
            substeps: None,
            solver: None,
            every: 1,
            dt_schedule: None,
            out: Some(PathBuf::from("unused.csv")),
            record: None,
        }
    }

    fn run_to_text(args: &SimulateArgs) -> (Summary, String) {
        let mut out = Vec::new();
        let summary = run(args, &mut out).expect("simulation runs");
        (summary, String::from_utf8(out).expect("CSV is UTF-8"))
    }

    /// `(step, time, particle, [x, y, z])` of each data row.
    fn rows(text: &str) -> Vec<(u64, f64, usize, [f64; 3])> {
        text.lines()
            .skip(1)
            .map(|line| {
                let f: Vec<&str> = line.split(',').collect();
                assert_eq!(f.len(), 6, "row {line}");
                let num = |i: usize| f[i].parse::<f64>().expect("a number");
                (
                    f[0].parse().expect("step"),
                    num(1),
                    f[2].parse().expect("particle"),
                    [num(3), num(4), num(5)],
                )
            })
            .collect()
    }

    #[test]
    fn writes_header_and_a_row_per_particle_per_step() {
        let (summary, text) = run_to_text(&args("pendulum", 10));
        assert_eq!(text.lines().next(), Some(CSV_HEADER));
        let rows = rows(&text);
        assert_eq!(rows.len(), 11 * 2);
        assert_eq!(summary.rows, 22);
        assert_eq!(summary.steps, 10);
        assert_eq!((rows[0].0, rows[0].2), (0, 0));
        assert_eq!((rows[21].0, rows[21].2), (10, 1));
        assert!((rows[21].1 - 10.0 / 60.0).abs() < 1e-12);
        // The pivot does not move; the bob falls.
        assert_eq!(rows[20].3, [0.0, 2.0, 0.0]);
        assert!(rows[21].3[1] < rows[1].3[1]);
    }

    #[test]
    fn flags_override_the_scene() {
        let mut a = args("pendulum", 4);
        a.dt = Some(0.01);
        a.every = 2;
        let (summary, text) = run_to_text(&a);
        assert!((summary.simulated_time - 0.04).abs() < 1e-12);
        let steps: Vec<u64> = rows(&text).iter().map(|r| r.0).collect();
        assert_eq!(steps, vec![0, 0, 2, 2, 4, 4]);
    }

    /// A scene file of one particle falling from rest at `y = 0`, stepped at
    /// `world` (TOML lines of the `[world]` table), in the temp directory.
    fn free_fall_scene(tag: &str, world: &str) -> PathBuf {
        let path =
            std::env::temp_dir().join(format!("quiver-simulate-{tag}-{}.toml", std::process::id()));
        let text = format!("[world]\n{world}\n[[particle]]\nposition = [0, 0, 0]\nmass = 1\n");
        std::fs::write(&path, text).expect("temp scene");
        path
    }

    /// `--dt` and `--substeps` build the world at that step: the run is bit
    /// for bit the scene with that step in its file, and a free fall is on
    /// the closed form `-g t² / 2` (a built world switched to `--dt 0.1`
    /// started 2.45 m off it after 6 s).
    #[test]
    fn dt_and_substeps_flags_build_the_world_at_that_step() {
        let plain = free_fall_scene("plain", "");
        let written = free_fall_scene("written", "dt = 0.1\nsubsteps = 10");
        let mut flagged = args(&plain.display().to_string(), 60);
        flagged.dt = Some(0.1);
        flagged.substeps = Some(10);
        let (_, from_flags) = run_to_text(&flagged);
        let (_, from_file) = run_to_text(&args(&written.display().to_string(), 60));
        assert_eq!(from_flags, from_file);
        for substeps in [1, 10] {
            flagged.substeps = Some(substeps);
            let (summary, text) = run_to_text(&flagged);
            let last = rows(&text).pop().expect("rows");
            let t = summary.simulated_time;
            let exact = -0.5 * 9.81 * t * t;
            assert!(
                (last.3[1] - exact).abs() < 1e-9,
                "{substeps} substeps: y {} after {t} s, closed form {exact}",
                last.3[1]
            );
        }
        for path in [plain, written] {
            std::fs::remove_file(path).expect("temp scene");
        }
    }

    #[test]
    fn schedule_changes_dt_at_its_steps() {
        let mut a = args("pendulum", 4);
        a.dt_schedule = Some("0:0.01,2:0.02".parse().expect("valid"));
        let (summary, _) = run_to_text(&a);
        assert!((summary.simulated_time - (0.01 * 2.0 + 0.02 * 2.0)).abs() < 1e-12);
    }

    #[test]
    fn bad_flags_are_named() {
        let mut a = args("pendulum", 1);
        a.dt = Some(0.0);
        let e = run(&a, &mut Vec::new()).expect_err("dt 0");
        assert!(format!("{e:#}").contains("invalid --dt 0"), "{e:#}");
        let mut a = args("pendulum", 1);
        a.substeps = Some(0);
        let e = run(&a, &mut Vec::new()).expect_err("substeps 0");
        assert!(format!("{e:#}").contains("invalid --substeps 0"), "{e:#}");
        assert!(parse_solver("newton").is_err());
        assert_eq!(parse_solver("jacobi"), Ok(SolverKind::Jacobi));
    }

    #[test]
    fn unknown_scene_lists_the_builtins() {
        let e = run(&args("nope", 1), &mut Vec::new()).expect_err("unknown scene");
        let message = format!("{e:#}");
        for name in library::names() {
            assert!(message.contains(name), "{message}");
        }
    }

    #[test]
    fn every_builtin_runs_with_both_solvers() {
        for name in library::names() {
            for solver in [SolverKind::GaussSeidel, SolverKind::Jacobi] {
                let mut a = args(name, 30);
                a.solver = Some(solver);
                a.every = 30;
                let (summary, text) = run_to_text(&a);
                assert!(summary.final_violation.is_finite());
                assert!(
                    rows(&text)
                        .iter()
                        .all(|r| r.3.iter().all(|v| v.is_finite()))
                );
            }
        }
    }
}
