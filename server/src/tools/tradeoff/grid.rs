//! The sweep: the knobs a user can turn (step, substeps, iterations, solver,
//! tolerance), each a comma list on the command line, and every combination of
//! them as one [`Setting`].

use std::fmt;

use quiver_physics::{SolverKind, SolverSettings};

/// One combination of the knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setting {
    /// The step (s).
    pub dt: f64,
    pub substeps: u32,
    pub iterations: u32,
    pub solver: SolverKind,
    /// Stop iterating below this violation (m); 0 runs every iteration.
    pub tolerance: f64,
}

impl Setting {
    /// The scene's own solver settings with this setting's knobs.
    pub fn solver_settings(&self, base: SolverSettings) -> SolverSettings {
        SolverSettings {
            iterations: self.iterations,
            tolerance: self.tolerance,
            substeps: self.substeps,
            solver: self.solver,
            ..base
        }
    }

    /// The integration step `h = dt / substeps`.
    pub fn substep_dt(&self) -> f64 {
        self.dt / f64::from(self.substeps)
    }

    /// Steps to reach `seconds` (at least one).
    pub fn steps_for(&self, seconds: f64) -> u64 {
        ((seconds / self.dt).round() as u64).max(1)
    }
}

/// `120Hz 4x8 GS` (tick rate, substeps × iterations, solver), plus `tol=` when set.
impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}Hz {}x{} {}",
            format_hz(self.dt),
            self.substeps,
            self.iterations,
            solver_short(self.solver)
        )?;
        if self.tolerance > 0.0 {
            write!(f, " tol={}", self.tolerance)?;
        }
        Ok(())
    }
}

/// The tick rate `1/dt`, without decimals when it is (nearly) whole.
pub fn format_hz(dt: f64) -> String {
    let hz = 1.0 / dt;
    if (hz - hz.round()).abs() < 1e-6 {
        format!("{}", hz.round())
    } else {
        format!("{hz:.2}")
    }
}

pub fn solver_short(kind: SolverKind) -> &'static str {
    match kind {
        SolverKind::GaussSeidel => "GS",
        SolverKind::Jacobi => "Jacobi",
    }
}

pub fn solver_name(kind: SolverKind) -> &'static str {
    match kind {
        SolverKind::GaussSeidel => "gauss-seidel",
        SolverKind::Jacobi => "jacobi",
    }
}

/// The lists to combine.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub dts: Vec<f64>,
    pub substeps: Vec<u32>,
    pub iterations: Vec<u32>,
    pub solvers: Vec<SolverKind>,
    pub tolerances: Vec<f64>,
}

impl Grid {
    /// Every combination: solver, then step, substeps, iterations, tolerance
    /// (the last varying fastest).
    pub fn settings(&self) -> Vec<Setting> {
        let mut out = Vec::new();
        for &solver in &self.solvers {
            for &dt in &self.dts {
                for &substeps in &self.substeps {
                    for &iterations in &self.iterations {
                        for &tolerance in &self.tolerances {
                            out.push(Setting {
                                dt,
                                substeps,
                                iterations,
                                solver,
                                tolerance,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// The smallest integration step of any setting.
    pub fn smallest_substep_dt(&self) -> f64 {
        let dt = self.dts.iter().copied().fold(f64::INFINITY, f64::min);
        let substeps = self.substeps.iter().copied().max().unwrap_or(1);
        dt / f64::from(substeps.max(1))
    }
}

/// A step: seconds (`0.0166`) or a tick rate (`60hz`).
pub fn parse_dt(text: &str) -> Result<f64, String> {
    let text = text.trim();
    let lower = text.to_ascii_lowercase();
    let dt = if let Some(hz) = lower.strip_suffix("hz") {
        let hz: f64 = hz
            .trim()
            .parse()
            .map_err(|e| format!("tick rate `{text}`: {e}"))?;
        if !(hz > 0.0) || !hz.is_finite() {
            return Err(format!("tick rate `{text}` must be positive"));
        }
        1.0 / hz
    } else {
        lower
            .strip_suffix('s')
            .unwrap_or(&lower)
            .trim()
            .parse()
            .map_err(|e| format!("step `{text}` (seconds, or a rate like 60hz): {e}"))?
    };
    if !(1.0e-6..=1.0).contains(&dt) {
        return Err(format!("step `{text}` is {dt} s: expected 1e-6 s to 1 s"));
    }
    Ok(dt)
}

/// `gauss-seidel` (or `gs`) or `jacobi`.
pub fn parse_solver(text: &str) -> Result<SolverKind, String> {
    match text.trim() {
        "gauss-seidel" | "gs" => Ok(SolverKind::GaussSeidel),
        "jacobi" => Ok(SolverKind::Jacobi),
        other => Err(format!(
            "unknown solver `{other}`: expected gauss-seidel or jacobi"
        )),
    }
}

/// A positive count (iterations may be 0: no projection at all).
pub fn parse_count(text: &str) -> Result<u32, String> {
    text.trim()
        .parse()
        .map_err(|e| format!("`{}`: {e}", text.trim()))
}

/// A length with a unit: `1cm`, `5mm`, `0.01m` or plain metres.
pub fn parse_length(text: &str) -> Result<f64, String> {
    let t = text.trim().to_ascii_lowercase();
    let (number, scale) = if let Some(n) = t.strip_suffix("mm") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("cm") {
        (n, 1e-2)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0)
    } else {
        (t.as_str(), 1.0)
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|e| format!("length `{text}` (e.g. 1cm, 5mm, 0.01m): {e}"))?;
    if !(value >= 0.0) || !value.is_finite() {
        return Err(format!("length `{text}` must be a finite number >= 0"));
    }
    Ok(value * scale)
}

/// `FROM:TO`, two steps (`60hz:30hz`).
pub fn parse_dt_pair(text: &str) -> Result<(f64, f64), String> {
    let (from, to) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}`: expected FROM:TO, e.g. 60hz:30hz"))?;
    Ok((parse_dt(from)?, parse_dt(to)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_and_rates() {
        assert_eq!(parse_dt("60hz"), Ok(1.0 / 60.0));
        assert_eq!(parse_dt("120Hz"), Ok(1.0 / 120.0));
        assert_eq!(parse_dt("0.01"), Ok(0.01));
        assert_eq!(parse_dt("0.01s"), Ok(0.01));
        assert!(parse_dt("0hz").is_err());
        assert!(parse_dt("2").is_err());
        assert!(parse_dt("fast").is_err());
        assert_eq!(parse_dt_pair("60hz:30hz"), Ok((1.0 / 60.0, 1.0 / 30.0)));
    }

    #[test]
    fn lengths() {
        assert_eq!(parse_length("1cm"), Ok(0.01));
        assert_eq!(parse_length("5mm"), Ok(0.005));
        assert_eq!(parse_length("0.2"), Ok(0.2));
        assert!(parse_length("-1cm").is_err());
    }

    #[test]
    fn grid_is_every_combination() {
        let grid = Grid {
            dts: vec![1.0 / 30.0, 1.0 / 60.0],
            substeps: vec![1, 2],
            iterations: vec![1, 4, 8],
            solvers: vec![SolverKind::GaussSeidel, SolverKind::Jacobi],
            tolerances: vec![0.0],
        };
        let settings = grid.settings();
        assert_eq!(settings.len(), 2 * 2 * 3 * 2);
        assert_eq!(settings[0].to_string(), "30Hz 1x1 GS");
        assert_eq!(settings[23].to_string(), "60Hz 2x8 Jacobi");
        assert_eq!(grid.smallest_substep_dt(), 1.0 / 120.0);
        assert_eq!(settings[0].steps_for(1.0), 30);
    }
}
