//! The picture (`--svg`): error against cost, log–log, one point per setting,
//! the Pareto front joined by a line, unstable settings as red crosses along
//! the top edge at their cost (so they are seen, not dropped), unresolved ones
//! as grey rings under a dashed line at the reference's own error. Drawn with
//! plotters' SVG backend; text is SVG `<text>`, rendered by the viewer.

use plotters::prelude::*;
use quiver_physics::SolverKind;

use super::pareto::ErrorMetric;
use super::sweep::Row;

/// Errors below this are drawn at it (a log axis has no zero).
pub const ERROR_FLOOR: f64 = 1e-9;

/// The SVG text of the picture.
pub fn svg(
    title: &str,
    rows: &[Row],
    metric: ErrorMetric,
    chosen: Option<usize>,
    own_error: Option<f64>,
) -> anyhow::Result<String> {
    let mut text = String::new();
    draw(&mut text, title, rows, metric, chosen, own_error)
        .map_err(|e| anyhow::anyhow!("cannot draw the picture: {e}"))?;
    Ok(text)
}

/// `(lo, hi)` of a log axis around `values`, padded by a factor.
fn log_range(values: impl Iterator<Item = f64>, fallback: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return fallback;
    }
    (lo / 2.0, (hi * 2.0).max(lo * 4.0))
}

fn draw(
    out: &mut String,
    title: &str,
    rows: &[Row],
    metric: ErrorMetric,
    chosen: Option<usize>,
    own_error: Option<f64>,
) -> Result<(), Box<dyn std::error::Error>> {
    let ms = |row: &Row| row.cost * 1e3;
    let value = |row: &Row| metric.of(row).map(|e| e.max(ERROR_FLOOR));
    let (x0, x1) = log_range(rows.iter().map(ms), (1e-3, 1.0));
    let (y0, y1) = log_range(
        rows.iter()
            .filter_map(value)
            .chain(own_error.map(|e| e.max(ERROR_FLOOR))),
        (1e-6, 1.0),
    );
    let root = SVGBackend::with_string(out, (960, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("wall time per simulated second (ms), median")
        .y_desc(metric.axis_label())
        .x_label_formatter(&|v| format!("{v:.3}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;

    let mut front: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.pareto)
        .filter_map(|r| value(r).map(|e| (ms(r), e)))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart
        .draw_series(LineSeries::new(
            front.iter().copied(),
            BLACK.stroke_width(2),
        ))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));

    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    for (kind, colour, name) in [
        (SolverKind::GaussSeidel, blue, "Gauss-Seidel"),
        (SolverKind::Jacobi, orange, "Jacobi"),
    ] {
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.setting.solver == kind && metric.resolved(r))
            .filter_map(|r| value(r).map(|e| (ms(r), e)))
            .collect();
        if points.is_empty() {
            continue;
        }
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
    }

    let grey = RGBColor(150, 150, 150);
    let hidden: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| !metric.resolved(r))
        .filter_map(|r| value(r).map(|e| (ms(r), e)))
        .collect();
    if !hidden.is_empty() {
        chart
            .draw_series(
                hidden
                    .iter()
                    .map(|&p| Circle::new(p, 4, grey.stroke_width(1))),
            )?
            .label("unresolved (below the reference's own error)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, grey.stroke_width(1)));
    }
    if let Some(e) = own_error.filter(|e| e.is_finite() && *e > 0.0) {
        let e = e.max(ERROR_FLOOR);
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, e), (x1, e)],
                6,
                4,
                grey.stroke_width(1),
            ))?
            .label("the reference's own error")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
    }

    let unstable: Vec<f64> = rows.iter().filter(|r| !r.is_stable()).map(ms).collect();
    if !unstable.is_empty() {
        let top = y1 / 1.3;
        chart
            .draw_series(
                unstable
                    .iter()
                    .map(|&x| Cross::new((x, top), 6, RED.stroke_width(2))),
            )?
            .label("unstable (drawn at the top)")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(2)));
    }

    let label_style = ("sans-serif", 12).into_font().color(&BLACK);
    for (i, row) in rows.iter().enumerate() {
        if !(row.pareto || chosen == Some(i)) {
            continue;
        }
        if let Some(e) = value(row) {
            let text = if chosen == Some(i) {
                format!("{} (chosen)", row.setting)
            } else {
                row.setting.to_string()
            };
            chart.draw_series(std::iter::once(
                EmptyElement::at((ms(row), e)) + Text::new(text, (6, -14), label_style.clone()),
            ))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
