//! The Pareto front of cost against error, and the cheapest setting that meets
//! the user's targets. An unresolved setting (closer to the reference than the
//! reference's own error) is never on the position front nor chosen: how good
//! it is cannot be told.

use super::sweep::Row;

/// Which error the front and the picture use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ErrorMetric {
    /// RMS distance from the reference, averaged over the horizon.
    Position,
    /// Largest relative stretch of rods and ropes.
    Stretch,
    /// Deepest contact penetration.
    Penetration,
}

impl ErrorMetric {
    /// The row's value of this error; `None` when the scene has no such
    /// quantity or the run was unstable.
    pub fn of(self, row: &Row) -> Option<f64> {
        if !row.is_stable() {
            return None;
        }
        let value = match self {
            ErrorMetric::Position => Some(row.error),
            ErrorMetric::Stretch => row.max_stretch,
            ErrorMetric::Penetration => row.max_penetration,
        };
        value.filter(|v| v.is_finite())
    }

    pub fn axis_label(self) -> &'static str {
        match self {
            ErrorMetric::Position => "RMS position error over the horizon (m)",
            ErrorMetric::Stretch => "largest relative stretch",
            ErrorMetric::Penetration => "deepest penetration (m)",
        }
    }

    /// Whether the row's value can be trusted: the reference resolves the
    /// position error; stretch and penetration are the run's own.
    pub fn resolved(self, row: &Row) -> bool {
        self != ErrorMetric::Position || row.is_resolved()
    }
}

/// Marks the stable (and, for position, resolved) rows no other such row
/// beats on both cost and error (one strictly). Returns how many were marked.
pub fn mark_front(rows: &mut [Row], metric: ErrorMetric) -> usize {
    let mut order: Vec<usize> = (0..rows.len())
        .filter(|&i| {
            metric.of(&rows[i]).is_some() && metric.resolved(&rows[i]) && rows[i].cost.is_finite()
        })
        .collect();
    order.sort_by(|&a, &b| {
        rows[a]
            .cost
            .total_cmp(&rows[b].cost)
            .then(error(&rows[a], metric).total_cmp(&error(&rows[b], metric)))
    });
    let mut best = f64::INFINITY;
    let mut marked = 0;
    for row in rows.iter_mut() {
        row.pareto = false;
    }
    for i in order {
        let e = error(&rows[i], metric);
        if e < best {
            best = e;
            rows[i].pareto = true;
            marked += 1;
        }
    }
    marked
}

fn error(row: &Row, metric: ErrorMetric) -> f64 {
    metric.of(row).unwrap_or(f64::INFINITY)
}

/// What a setting must reach to be chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Targets {
    /// Largest RMS position error over the horizon (m).
    pub position: Option<f64>,
    /// Largest relative stretch.
    pub stretch: Option<f64>,
}

impl Targets {
    pub fn any(&self) -> bool {
        self.position.is_some() || self.stretch.is_some()
    }

    /// Whether a stable row meets every target given, unresolved or not. A
    /// stretch target on a scene without rods or ropes is met trivially.
    pub fn met_by(&self, row: &Row) -> bool {
        row.is_stable()
            && self.position.is_none_or(|t| row.error <= t)
            && self
                .stretch
                .is_none_or(|t| row.max_stretch.is_none_or(|s| s <= t))
    }
}

/// The index of the cheapest resolved row that meets the targets.
pub fn cheapest_meeting(rows: &[Row], targets: &Targets) -> Option<usize> {
    (0..rows.len())
        .filter(|&i| rows[i].is_resolved() && targets.met_by(&rows[i]))
        .min_by(|&a, &b| rows[a].cost.total_cmp(&rows[b].cost))
}

/// How many unresolved rows meet the targets (none of them can be chosen).
pub fn unresolved_meeting(rows: &[Row], targets: &Targets) -> usize {
    rows.iter()
        .filter(|r| r.unresolved && targets.met_by(r))
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::tradeoff::grid::Setting;
    use crate::tools::tradeoff::measure::Instability;
    use crate::tools::tradeoff::retention::Retention;
    use quiver_physics::SolverKind;

    fn row(cost: f64, error: f64, unstable: bool) -> Row {
        Row {
            setting: Setting {
                dt: 1.0 / 60.0,
                substeps: 1,
                iterations: 1,
                solver: SolverKind::GaussSeidel,
                tolerance: 0.0,
            },
            steps: 60,
            time: 1.0,
            step_seconds: cost / 60.0,
            cost,
            error,
            unresolved: false,
            rms_error: error,
            max_error: error,
            max_stretch: Some(error / 10.0),
            max_penetration: None,
            energy_drift: 0.0,
            energy_drift_vs_reference: 0.0,
            unstable: unstable.then_some((Instability::EnergyGain, 0.5)),
            retention: Retention {
                spin: 0.5,
                swing: 0.5,
            },
            pareto: false,
        }
    }

    #[test]
    fn front_skips_dominated_and_unstable() {
        let mut rows = vec![
            row(1.0, 0.5, false),
            row(2.0, 0.6, false), // dominated by the first
            row(3.0, 0.1, false),
            row(0.5, 0.01, true), // unstable: never on the front
            row(4.0, 0.1, false), // ties the third at a higher cost
        ];
        assert_eq!(mark_front(&mut rows, ErrorMetric::Position), 2);
        let marked: Vec<bool> = rows.iter().map(|r| r.pareto).collect();
        assert_eq!(marked, vec![true, false, true, false, false]);
        assert_eq!(mark_front(&mut rows, ErrorMetric::Penetration), 0);
    }

    #[test]
    fn cheapest_meeting_the_targets() {
        let rows = vec![
            row(1.0, 0.5, false),
            row(3.0, 0.005, false),
            row(0.5, 0.001, true),
            row(5.0, 0.001, false),
        ];
        let targets = Targets {
            position: Some(0.01),
            stretch: None,
        };
        assert_eq!(cheapest_meeting(&rows, &targets), Some(1));
        let strict = Targets {
            position: Some(0.01),
            stretch: Some(0.0002),
        };
        assert_eq!(cheapest_meeting(&rows, &strict), Some(3));
        let impossible = Targets {
            position: Some(1e-9),
            stretch: None,
        };
        assert_eq!(cheapest_meeting(&rows, &impossible), None);
    }

    #[test]
    fn an_unresolved_row_is_never_chosen_nor_on_the_front() {
        let mut rows = vec![row(1.0, 0.5, false), row(3.0, 0.001, false)];
        rows[1].unresolved = true;
        let targets = Targets {
            position: Some(0.01),
            stretch: None,
        };
        assert_eq!(cheapest_meeting(&rows, &targets), None);
        assert_eq!(unresolved_meeting(&rows, &targets), 1);
        assert_eq!(mark_front(&mut rows, ErrorMetric::Position), 1);
        assert!(rows[0].pareto && !rows[1].pareto);
        // Its stretch is its own: on the stretch front it may stand.
        assert_eq!(mark_front(&mut rows, ErrorMetric::Stretch), 2);
    }
}
