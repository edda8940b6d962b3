//! The sweep as a text table (stdout) and as CSV (`--csv`).

use std::io::{self, Write};

use super::grid::{format_hz, solver_name};
use super::sweep::Row;

/// The CSV header, exactly.
pub const CSV_HEADER: &str = "hz,dt,substeps,iterations,solver,tolerance,steps,simulated_s,\
step_us,ms_per_simulated_s,horizon_error_m,unresolved,rms_error_m,max_error_m,max_stretch,\
max_penetration_m,energy_drift_j_per_s,energy_drift_vs_reference_j_per_s,spin_kept,swing_kept,\
status,unstable_at_s,pareto";

/// `12.3` for a value, `-` for none.
fn opt(value: Option<f64>, format: impl Fn(f64) -> String) -> String {
    value.map_or_else(|| "-".to_owned(), format)
}

fn status(row: &Row) -> String {
    match row.unstable {
        Some((kind, at)) => format!("UNSTABLE {kind} @{at:.2}s"),
        None if row.unresolved => "unresolved".to_owned(),
        None => "ok".to_owned(),
    }
}

/// The table, one line per setting; `*` marks the Pareto front, `<` the
/// chosen one. `err m` is the score (RMS over the horizon), `end err m` the
/// RMS distance at the end.
pub fn write_table(out: &mut impl Write, rows: &[Row], chosen: Option<usize>) -> io::Result<()> {
    writeln!(
        out,
        "{:<24} {:>9} {:>10} {:>10} {:>10} {:>9} {:>8} {:>9} {:>6} {:>7}  status",
        "setting (Hz sub x it)",
        "step us",
        "ms/sim-s",
        "err m",
        "end err m",
        "stretch %",
        "pen. mm",
        "drift J/s",
        "spin %",
        "swing %",
    )?;
    for (i, row) in rows.iter().enumerate() {
        let mark = match (row.pareto, chosen == Some(i)) {
            (true, true) => "*<",
            (true, false) => "* ",
            (false, true) => " <",
            (false, false) => "  ",
        };
        let unstable = !row.is_stable();
        let err = |v: f64| {
            if unstable {
                "-".to_owned()
            } else {
                format!("{v:.3e}")
            }
        };
        writeln!(
            out,
            "{mark}{:<22} {:>9.2} {:>10.3} {:>10} {:>10} {:>9} {:>8} {:>9} {:>6.1} {:>7.1}  {}",
            row.setting.to_string(),
            row.step_seconds * 1e6,
            row.cost * 1e3,
            err(row.error),
            err(row.rms_error),
            opt(row.max_stretch, |s| format!("{:.3}", s * 100.0)),
            opt(row.max_penetration, |p| format!("{:.2}", p * 1e3)),
            format!("{:+.3}", row.energy_drift),
            row.retention.spin * 100.0,
            row.retention.swing * 100.0,
            status(row),
        )?;
    }
    Ok(())
}

/// The same rows as CSV (numbers in full precision, `NaN` for errors of
/// unstable runs, empty fields for metrics the scene does not have).
pub fn write_csv(out: &mut impl Write, rows: &[Row]) -> io::Result<()> {
    writeln!(out, "{CSV_HEADER}")?;
    for row in rows {
        let s = &row.setting;
        let (state, at) = match row.unstable {
            Some((kind, at)) => (kind.to_string(), at.to_string()),
            None => ("ok".to_owned(), String::new()),
        };
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            format_hz(s.dt),
            s.dt,
            s.substeps,
            s.iterations,
            solver_name(s.solver),
            s.tolerance,
            row.steps,
            row.time,
            row.step_seconds * 1e6,
            row.cost * 1e3,
            row.error,
            row.unresolved,
            row.rms_error,
            row.max_error,
            row.max_stretch.map(|v| v.to_string()).unwrap_or_default(),
            row.max_penetration
                .map(|v| v.to_string())
                .unwrap_or_default(),
            row.energy_drift,
            row.energy_drift_vs_reference,
            row.retention.spin,
            row.retention.swing,
            state,
            at,
            row.pareto,
        )?;
    }
    Ok(())
}
