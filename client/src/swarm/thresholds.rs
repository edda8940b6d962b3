//! Pass/fail gates for a load test (`--max-loss 1%`, `--max-rtt-p99 50ms`;
//! the flags are read by `quiver_flags`).

use super::report::Report;

/// Limits a run must hold; `None` is no limit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Thresholds {
    /// Largest fraction of the snapshot datagrams the server sent that may
    /// be lost, over all clients (0.01 = 1%; [`Report::delivery`]).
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
                "snapshot datagram loss {:.2}% is over --max-loss {:.2}%",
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

#[cfg(test)]
mod tests {
    use super::*;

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
