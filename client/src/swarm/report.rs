//! The swarm's report: a table for people and JSON for scripts. The JSON's
//! top-level keys are fixed (scripts read them): `bots`, `connected`,
//! `dropped`, `snapshots_expected`, `snapshots_received`,
//! `snapshot_interval_ms` and `rtt_ms` (each `{p50, p99, max}`),
//! `bytes_down_per_s`, `bytes_up_per_s` (per client, mean), `corrections`
//! (`{count, p99_m}`), `server_tick_ms` (`{p50, p99}`); the rest are extras.

use std::time::Duration;

use serde::Serialize;

use quiver_protocol::stats::Histogram;

use crate::core::{ClientCounters, ClientMetrics};

/// How one bot's session went.
#[derive(Clone, Debug)]
pub struct BotOutcome {
    pub name: String,
    /// The connection and `Welcome` succeeded.
    pub connected: bool,
    /// It ended before its time (the reason).
    pub dropped: Option<String>,
    pub connect_error: Option<String>,
    pub played: Duration,
    pub metrics: ClientMetrics,
    pub counters: ClientCounters,
    /// Server time between snapshots, from the `Welcome`.
    pub snapshot_spacing: f64,
    /// Datagrams dropped on arrival while the bot was too far behind.
    pub datagrams_shed: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Spread {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Spread {
    fn of(h: &Histogram) -> Self {
        if h.count() == 0 {
            return Self::default();
        }
        Self {
            p50: h.quantile(0.5),
            p99: h.quantile(0.99),
            max: h.max(),
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Corrections {
    pub count: u64,
    pub p99_m: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ServerTick {
    pub p50: f64,
    pub p99: f64,
}

/// Everything the load test reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    pub bots: usize,
    pub connected: usize,
    pub dropped: usize,
    pub snapshots_expected: u64,
    pub snapshots_received: u64,
    pub snapshot_interval_ms: Spread,
    pub rtt_ms: Spread,
    pub bytes_down_per_s: f64,
    pub bytes_up_per_s: f64,
    pub corrections: Corrections,
    pub server_tick_ms: ServerTick,
    // Extras.
    pub connections_attempted: usize,
    pub connections_established: usize,
    pub connect_errors: usize,
    /// received / expected over all clients (1 when nothing was expected).
    pub delivery: f64,
    /// The worst single client's received / expected.
    pub worst_client_delivery: f64,
    /// The largest prediction error after warm-up over all clients (m).
    pub largest_prediction_error_m: f64,
    /// The longest time any client's prediction error stayed above 10 cm (s).
    pub longest_error_run_s: f64,
    pub inputs_late: u64,
    /// Reconciliations with the server's snapshots, and the ticks they
    /// replayed (rewinding to each snapshot and replaying the inputs since).
    pub reconciliations: u64,
    pub ticks_replayed: u64,
    /// Snapshots that confirmed a prediction (no rewind), and reconciliations
    /// put off while the replay budget was spent.
    pub predictions_confirmed: u64,
    pub reconciliations_deferred: u64,
    /// Datagrams the bots dropped on arrival while too far behind to use
    /// them (they count as not received).
    pub datagrams_shed: u64,
    /// Of `bytes_down_per_s`, the snapshot datagrams' (per client, mean):
    /// what `--client-kbps` limits.
    pub snapshot_bytes_down_per_s: f64,
    pub duration_s: f64,
    pub first_errors: Vec<String>,
    /// The hostile traffic sent during the run, when there was any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attack: Option<AttackSummary>,
}

/// The attack of a load-under-attack run, in the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AttackSummary {
    pub udp_garbage: usize,
    pub quic_garbage: usize,
    pub bad_token_attempts: usize,
    pub bad_token_refused: usize,
    pub bad_token_admitted: usize,
}

impl From<&super::attack::AttackOutcome> for AttackSummary {
    fn from(a: &super::attack::AttackOutcome) -> Self {
        Self {
            udp_garbage: a.udp_sent,
            quic_garbage: a.quic_garbage_sent,
            bad_token_attempts: a.bad_token_attempts,
            bad_token_refused: a.bad_token_refused,
            bad_token_admitted: a.bad_token_admitted,
        }
    }
}

impl Report {
    pub fn from_outcomes(outcomes: &[BotOutcome], duration_s: f64) -> Self {
        let mut intervals = Histogram::default();
        let mut rtts = Histogram::default();
        let mut errors = Histogram::default();
        let mut ticks = Histogram::default();
        let mut report = Report {
            bots: outcomes.len(),
            connections_attempted: outcomes.len(),
            duration_s,
            worst_client_delivery: 1.0,
            ..Report::default()
        };
        let (mut down, mut up, mut played) = (0u64, 0u64, 0.0f64);
        let mut snapshot_down = 0u64;
        for o in outcomes {
            if !o.connected {
                report.connect_errors += 1;
                if report.first_errors.len() < 5
                    && let Some(e) = &o.connect_error
                {
                    report.first_errors.push(format!("{}: {e}", o.name));
                }
                continue;
            }
            report.connected += 1;
            report.connections_established += 1;
            if let Some(reason) = &o.dropped {
                report.dropped += 1;
                if report.first_errors.len() < 5 {
                    report
                        .first_errors
                        .push(format!("{}: dropped: {reason}", o.name));
                }
            }
            let m = &o.metrics;
            let expected = m.snapshots_expected(o.snapshot_spacing);
            let received = m.snapshots_received.min(expected);
            report.snapshots_expected += expected;
            report.snapshots_received += received;
            if expected > 0 {
                report.worst_client_delivery = report
                    .worst_client_delivery
                    .min(received as f64 / expected as f64);
            }
            intervals.merge(&m.snapshot_interval_ms);
            rtts.merge(&m.rtt_ms);
            errors.merge(&m.prediction_error_m);
            ticks.merge(&m.server_tick_ms_p50);
            report.corrections.count += m.corrections;
            report.server_tick_ms.p99 = report.server_tick_ms.p99.max(m.server_tick_ms_p99_max);
            report.largest_prediction_error_m = report
                .largest_prediction_error_m
                .max(m.largest_error_after_warm_up);
            report.longest_error_run_s = report.longest_error_run_s.max(m.longest_error_run);
            report.inputs_late += m.inputs_late;
            report.reconciliations += m.reconciliations;
            report.ticks_replayed += m.ticks_replayed;
            report.predictions_confirmed += m.predictions_confirmed;
            report.reconciliations_deferred += m.reconciliations_deferred;
            report.datagrams_shed += o.datagrams_shed;
            down += m.bytes_down;
            snapshot_down += m.snapshot_bytes_down;
            up += m.bytes_up;
            played += o.played.as_secs_f64();
        }
        report.snapshot_interval_ms = Spread::of(&intervals);
        report.rtt_ms = Spread::of(&rtts);
        report.corrections.p99_m = if errors.count() > 0 {
            errors.quantile(0.99)
        } else {
            0.0
        };
        report.server_tick_ms.p50 = if ticks.count() > 0 {
            ticks.quantile(0.5)
        } else {
            0.0
        };
        if played > 0.0 {
            report.bytes_down_per_s = down as f64 / played;
            report.bytes_up_per_s = up as f64 / played;
            report.snapshot_bytes_down_per_s = snapshot_down as f64 / played;
        }
        report.delivery = if report.snapshots_expected > 0 {
            report.snapshots_received as f64 / report.snapshots_expected as f64
        } else {
            1.0
        };
        if report.connected == 0 {
            report.worst_client_delivery = 0.0;
        }
        report
    }

    /// The table printed at the end of a run.
    pub fn table(&self) -> String {
        let rows = [
            ("bots", format!("{}", self.bots)),
            (
                "connected / dropped / failed",
                format!(
                    "{} / {} / {}",
                    self.connected, self.dropped, self.connect_errors
                ),
            ),
            (
                "snapshots received / expected",
                format!(
                    "{} / {} ({:.2}%, worst client {:.2}%)",
                    self.snapshots_received,
                    self.snapshots_expected,
                    self.delivery * 100.0,
                    self.worst_client_delivery * 100.0
                ),
            ),
            (
                "snapshot interval p50 / p99 / max",
                format!(
                    "{:.1} / {:.1} / {:.1} ms",
                    self.snapshot_interval_ms.p50,
                    self.snapshot_interval_ms.p99,
                    self.snapshot_interval_ms.max
                ),
            ),
            (
                "RTT p50 / p99 / max",
                format!(
                    "{:.2} / {:.2} / {:.2} ms",
                    self.rtt_ms.p50, self.rtt_ms.p99, self.rtt_ms.max
                ),
            ),
            (
                "down / up per client",
                format!(
                    "{:.0} / {:.0} B/s (snapshots {:.0} B/s)",
                    self.bytes_down_per_s, self.bytes_up_per_s, self.snapshot_bytes_down_per_s
                ),
            ),
            (
                "corrections > 1 cm (p99 error)",
                format!(
                    "{} ({:.1} mm)",
                    self.corrections.count,
                    self.corrections.p99_m * 1e3
                ),
            ),
            (
                "largest prediction error after warm-up",
                format!("{:.1} mm", self.largest_prediction_error_m * 1e3),
            ),
            (
                "server tick p50 / worst-window p99",
                format!(
                    "{:.2} / {:.2} ms",
                    self.server_tick_ms.p50, self.server_tick_ms.p99
                ),
            ),
        ];
        let width = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
        let mut out = String::new();
        for (k, v) in rows {
            out.push_str(&format!("{k:<width$}  {v}\n"));
        }
        for e in &self.first_errors {
            out.push_str(&format!("  {e}\n"));
        }
        out
    }
}
