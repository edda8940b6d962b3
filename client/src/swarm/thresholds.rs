//! Pass/fail gates for a load test (`--max-loss 1%`, `--max-rtt-p99 50ms`).

use super::Report;

/// Limits a run must hold; `None` is no limit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Thresholds {
    /// Largest fraction of snapshots lost over all clients (0.01 = 1%).
    pub max_loss: Option<f64>,
    pub max_rtt_p99_ms: Option<f64>,
    pub max_server_tick_p99_ms: Option<f64>,
}

impl Thresholds {
    /// Every limit the report breaks, said in words.
    pub fn violations(&self, report: &Report) -> Vec<String> {
        let mut out = Vec::new();
        let loss = 1.0 - report.delivery;
        if let Some(max) = self.max_loss
            && loss > max
        {
            out.push(format!(
                "snapshot loss {:.2}% is over --max-loss {:.2}%",
                loss * 100.0,
                max * 100.0
            ));
        }
        if let Some(max) = self.max_rtt_p99_ms
            && report.rtt_ms.p99 > max
        {
            out.push(format!(
                "RTT p99 {:.2} ms is over --max-rtt-p99 {max} ms",
                report.rtt_ms.p99
            ));
        }
        if let Some(max) = self.max_server_tick_p99_ms
            && report.server_tick_ms.p99 > max
        {
            out.push(format!(
                "server tick p99 {:.2} ms is over --max-tick-p99 {max} ms",
                report.server_tick_ms.p99
            ));
        }
        if report.connected < report.bots {
            out.push(format!(
                "only {} of {} bots connected",
                report.connected, report.bots
            ));
        }
        out
    }
}

/// `1%`, `0.5%` or a plain fraction `0.01`.
pub fn parse_percent(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let value = match t.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map(|v| v / 100.0),
        None => t.parse::<f64>(),
    }
    .map_err(|_| format!("`{text}` is not a percentage (like 1% or 0.01)"))?;
    if !(0.0..=1.0).contains(&value) {
        return Err(format!("`{text}` is not between 0% and 100%"));
    }
    Ok(value)
}

/// `50ms`, `0.05s`, or plain milliseconds `50`.
pub fn parse_duration_ms(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let parsed = if let Some(ms) = t.strip_suffix("ms") {
        ms.trim().parse::<f64>()
    } else if let Some(s) = t.strip_suffix('s') {
        s.trim().parse::<f64>().map(|v| v * 1e3)
    } else {
        t.parse::<f64>()
    };
    match parsed {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{text}` is not a duration (like 50ms or 0.05s)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_parse_with_units_and_refuse_nonsense() {
        assert_eq!(parse_percent("1%"), Ok(0.01));
        assert_eq!(parse_percent("0.02"), Ok(0.02));
        assert!(parse_percent("150%").is_err());
        assert!(parse_percent("lots").expect_err("bad").contains("lots"));
        assert_eq!(parse_duration_ms("50ms"), Ok(50.0));
        assert_eq!(parse_duration_ms("0.5s"), Ok(500.0));
        assert_eq!(parse_duration_ms("20"), Ok(20.0));
        assert!(parse_duration_ms("-3ms").is_err());
    }

    #[test]
    fn a_broken_limit_is_named() {
        let report = Report {
            bots: 2,
            connected: 2,
            snapshots_expected: 100,
            snapshots_received: 97,
            delivery: 0.97,
            ..Report::default()
        };
        let gates = Thresholds {
            max_loss: Some(0.01),
            ..Thresholds::default()
        };
        let v = gates.violations(&report);
        assert_eq!(v.len(), 1);
        assert!(v[0].contains("--max-loss"), "{v:?}");
        assert!(Thresholds::default().violations(&report).is_empty());
    }
}
