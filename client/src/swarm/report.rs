//! The swarm's report: a table for people and JSON for scripts. The JSON's
//! top-level keys are fixed (scripts read them): `bots`, `connected`,
//! `dropped`, `snapshots_expected`, `snapshots_received`,
//! `snapshot_interval_ms` and `rtt_ms` (each `{p50, p99, max}`),
//! `bytes_down_per_s`, `bytes_up_per_s` (per client, mean), `corrections`
//! (`{count, p99_m}`), `server_tick_ms` (`{p50, p99}`); the rest are extras.
//!
//! The report carries its distributions whole (`histograms`), so the reports
//! of several load processes (`load --shard K/N`) merge ([`Report::merge`])
//! into the percentiles of all their bots together: counts add, histograms
//! merge, per-client rates are weighted by the bot-seconds behind them, the
//! worst client and the largest errors are the worst of any part.

use std::time::Duration;

use serde::{Deserialize, Serialize};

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

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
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

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Corrections {
    pub count: u64,
    pub p99_m: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ServerTick {
    pub p50: f64,
    pub p99: f64,
}

/// The distributions the spreads above are read from, over all bots.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Histograms {
    pub snapshot_interval_ms: Histogram,
    pub rtt_ms: Histogram,
    pub prediction_error_m: Histogram,
    /// Each stats message's median tick time, as every bot heard it.
    pub server_tick_ms: Histogram,
}

/// Everything the load test reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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
    /// Snapshot datagrams received over those the server queued for the
    /// bots (`received_of_sent` / `server_sent`): the loss on the way. When
    /// no bot heard two stats messages, `snapshots_received /
    /// snapshots_expected` stands in (1 when nothing was expected).
    pub delivery: f64,
    /// The worst single client's delivery, on the same terms.
    pub worst_client_delivery: f64,
    /// Snapshot datagrams the server says it queued for the bots, each bot
    /// counted between its first and newest stats message, and of those,
    /// the ones that arrived ([`crate::core::Delivery`]).
    #[serde(default)]
    pub server_sent: u64,
    #[serde(default)]
    pub received_of_sent: u64,
    /// `snapshots_received / snapshots_expected`: snapshots that arrived
    /// over those the snapshot rate called for in real time. Below
    /// `delivery` when the server fell behind its rate (its adaptive tick
    /// slowed, so it sent fewer) rather than lost what it sent.
    #[serde(default)]
    pub rate_kept: f64,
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
    /// Snapshot datagrams received and input datagrams sent, over all bots:
    /// with the byte rates, the sizes and rates `transport_ceiling` is run
    /// at to hold a bot against the transport alone.
    #[serde(default)]
    pub snapshot_datagrams: u64,
    #[serde(default)]
    pub input_datagrams: u64,
    pub duration_s: f64,
    /// What the bots predicted: `avatar`, `players`, `scene`, or `none`
    /// (pure load: their CPU is the transport and decoding, not a game
    /// client's).
    pub prediction: String,
    /// How often they sent inputs: `tick` or `snapshot`.
    pub input_rate: String,
    /// Seconds played, summed over the bots.
    pub bot_seconds: f64,
    /// This process's CPU time over the run (s), and per bot-second played
    /// (ms): ramp-up, handshakes and leaving included.
    pub cpu_s: f64,
    pub cpu_ms_per_bot_s: f64,
    /// The server's process CPU (s) over the longest window any bot saw in
    /// its stats messages, the player-seconds it hosted in that window, and
    /// their ratio (ms per player-second).
    pub server_cpu_s: f64,
    pub server_player_seconds: f64,
    pub server_cpu_ms_per_player_s: f64,
    pub first_errors: Vec<String>,
    /// Which shards (`K/N`) of a load split over processes this report
    /// holds: none for a whole run, several once merged.
    #[serde(default)]
    pub shards: Vec<String>,
    pub histograms: Histograms,
    /// The hostile traffic sent during the run, when there was any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attack: Option<AttackSummary>,
}

/// The attack of a load-under-attack run, in the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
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

/// Bytes over all bots, divided by their bot-seconds at the end.
#[derive(Clone, Copy, Debug, Default)]
struct Totals {
    down: f64,
    up: f64,
    snapshot_down: f64,
}

impl Report {
    pub fn from_outcomes(outcomes: &[BotOutcome], duration_s: f64) -> Self {
        let mut report = Report {
            bots: outcomes.len(),
            connections_attempted: outcomes.len(),
            duration_s,
            worst_client_delivery: 1.0,
            ..Report::default()
        };
        let mut totals = Totals::default();
        for o in outcomes {
            if !o.connected {
                report.connect_errors += 1;
                if let Some(e) = &o.connect_error {
                    report.note_error(format!("{}: {e}", o.name));
                }
                continue;
            }
            report.connected += 1;
            report.connections_established += 1;
            if let Some(reason) = &o.dropped {
                report.dropped += 1;
                report.note_error(format!("{}: dropped: {reason}", o.name));
            }
            let m = &o.metrics;
            let expected = m.snapshots_expected(o.snapshot_spacing);
            let received = m.snapshots_received.min(expected);
            report.snapshots_expected += expected;
            report.snapshots_received += received;
            report.server_sent += m.delivery.sent;
            report.received_of_sent += m.delivery.received.min(m.delivery.sent);
            let delivery = m
                .delivery
                .ratio()
                .or((expected > 0).then(|| received as f64 / expected as f64));
            if let Some(delivery) = delivery {
                report.worst_client_delivery = report.worst_client_delivery.min(delivery);
            }
            let h = &mut report.histograms;
            h.snapshot_interval_ms.merge(&m.snapshot_interval_ms);
            h.rtt_ms.merge(&m.rtt_ms);
            h.prediction_error_m.merge(&m.prediction_error_m);
            h.server_tick_ms.merge(&m.server_tick_ms_p50);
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
            report.snapshot_datagrams += o.counters.snapshot_datagrams;
            report.input_datagrams += o.counters.input_datagrams;
            report.take_server_cpu(
                m.server_cpu.cpu_s,
                m.server_cpu.player_seconds,
                m.server_cpu.ms_per_player_s(),
            );
            totals.down += m.bytes_down as f64;
            totals.snapshot_down += m.snapshot_bytes_down as f64;
            totals.up += m.bytes_up as f64;
            report.bot_seconds += o.played.as_secs_f64();
        }
        report.finish(totals);
        report
    }

    /// The reports of the shards of one load (or of any runs against one
    /// server) as one: see the module doc. `None` for no reports.
    pub fn merge(parts: &[Report]) -> Option<Self> {
        let first = parts.first()?;
        let mut report = Report {
            worst_client_delivery: 1.0,
            prediction: first.prediction.clone(),
            input_rate: first.input_rate.clone(),
            ..Report::default()
        };
        let mut totals = Totals::default();
        for p in parts {
            report.bots += p.bots;
            report.connected += p.connected;
            report.dropped += p.dropped;
            report.snapshots_expected += p.snapshots_expected;
            report.snapshots_received += p.snapshots_received;
            report.server_sent += p.server_sent;
            report.received_of_sent += p.received_of_sent;
            report.corrections.count += p.corrections.count;
            report.connections_attempted += p.connections_attempted;
            report.connections_established += p.connections_established;
            report.connect_errors += p.connect_errors;
            report.inputs_late += p.inputs_late;
            report.reconciliations += p.reconciliations;
            report.ticks_replayed += p.ticks_replayed;
            report.predictions_confirmed += p.predictions_confirmed;
            report.reconciliations_deferred += p.reconciliations_deferred;
            report.datagrams_shed += p.datagrams_shed;
            report.snapshot_datagrams += p.snapshot_datagrams;
            report.input_datagrams += p.input_datagrams;
            report.bot_seconds += p.bot_seconds;
            report.cpu_s += p.cpu_s;
            if p.connected > 0 {
                report.worst_client_delivery =
                    report.worst_client_delivery.min(p.worst_client_delivery);
            }
            report.largest_prediction_error_m = report
                .largest_prediction_error_m
                .max(p.largest_prediction_error_m);
            report.longest_error_run_s = report.longest_error_run_s.max(p.longest_error_run_s);
            report.server_tick_ms.p99 = report.server_tick_ms.p99.max(p.server_tick_ms.p99);
            report.duration_s = report.duration_s.max(p.duration_s);
            report.take_server_cpu(
                p.server_cpu_s,
                p.server_player_seconds,
                p.server_cpu_ms_per_player_s,
            );
            let h = &mut report.histograms;
            h.snapshot_interval_ms
                .merge(&p.histograms.snapshot_interval_ms);
            h.rtt_ms.merge(&p.histograms.rtt_ms);
            h.prediction_error_m.merge(&p.histograms.prediction_error_m);
            h.server_tick_ms.merge(&p.histograms.server_tick_ms);
            totals.down += p.bytes_down_per_s * p.bot_seconds;
            totals.up += p.bytes_up_per_s * p.bot_seconds;
            totals.snapshot_down += p.snapshot_bytes_down_per_s * p.bot_seconds;
            for e in &p.first_errors {
                report.note_error(e.clone());
            }
            report.shards.extend(p.shards.iter().cloned());
            if p.prediction != report.prediction {
                report.prediction = "mixed".into();
            }
            if p.input_rate != report.input_rate {
                report.input_rate = "mixed".into();
            }
            if report.attack.is_none() {
                report.attack.clone_from(&p.attack);
            }
        }
        let cpu_s = report.cpu_s;
        report.finish(totals);
        report.set_own_cpu(cpu_s);
        Some(report)
    }

    /// Keeps the first five errors.
    fn note_error(&mut self, error: String) {
        if self.first_errors.len() < 5 {
            self.first_errors.push(error);
        }
    }

    /// The server's CPU from the longest window seen so far.
    fn take_server_cpu(&mut self, cpu_s: f64, player_seconds: f64, ms_per_player_s: f64) {
        if player_seconds > self.server_player_seconds {
            self.server_player_seconds = player_seconds;
            self.server_cpu_s = cpu_s;
            self.server_cpu_ms_per_player_s = ms_per_player_s;
        }
    }

    /// The figures read from the sums and histograms gathered.
    fn finish(&mut self, totals: Totals) {
        let h = &self.histograms;
        self.snapshot_interval_ms = Spread::of(&h.snapshot_interval_ms);
        self.rtt_ms = Spread::of(&h.rtt_ms);
        self.corrections.p99_m = if h.prediction_error_m.count() > 0 {
            h.prediction_error_m.quantile(0.99)
        } else {
            0.0
        };
        self.server_tick_ms.p50 = if h.server_tick_ms.count() > 0 {
            h.server_tick_ms.quantile(0.5)
        } else {
            0.0
        };
        if self.bot_seconds > 0.0 {
            self.bytes_down_per_s = totals.down / self.bot_seconds;
            self.bytes_up_per_s = totals.up / self.bot_seconds;
            self.snapshot_bytes_down_per_s = totals.snapshot_down / self.bot_seconds;
        }
        self.rate_kept = if self.snapshots_expected > 0 {
            self.snapshots_received as f64 / self.snapshots_expected as f64
        } else {
            1.0
        };
        self.delivery = if self.server_sent > 0 {
            self.received_of_sent as f64 / self.server_sent as f64
        } else {
            self.rate_kept
        };
        if self.connected == 0 {
            self.worst_client_delivery = 0.0;
        }
    }

    /// Snapshot datagrams received and input datagrams sent per bot-second,
    /// with their mean sizes (the input's counts the control stream's few
    /// bytes too).
    fn datagram_rates(&self) -> String {
        let per_s = |n: u64| n as f64 / self.bot_seconds.max(f64::EPSILON);
        let size = |bytes_per_s: f64, n: u64| {
            if n == 0 { 0.0 } else { bytes_per_s / per_s(n) }
        };
        format!(
            "{:.1} / {:.1} per s ({:.0} / {:.0} B each)",
            per_s(self.snapshot_datagrams),
            per_s(self.input_datagrams),
            size(self.snapshot_bytes_down_per_s, self.snapshot_datagrams),
            size(self.bytes_up_per_s, self.input_datagrams),
        )
    }

    /// The load test's own CPU time over the run, `cpu_s` seconds.
    pub fn set_own_cpu(&mut self, cpu_s: f64) {
        self.cpu_s = cpu_s;
        self.cpu_ms_per_bot_s = if self.bot_seconds > 0.0 {
            cpu_s * 1e3 / self.bot_seconds
        } else {
            0.0
        };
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
                "snapshot datagrams received / sent",
                format!(
                    "{} / {} ({:.2}%, worst client {:.2}%)",
                    self.received_of_sent,
                    self.server_sent,
                    self.delivery * 100.0,
                    self.worst_client_delivery * 100.0
                ),
            ),
            (
                "snapshots received / due at the rate",
                format!(
                    "{} / {} ({:.2}%)",
                    self.snapshots_received,
                    self.snapshots_expected,
                    self.rate_kept * 100.0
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
            ("datagrams per client: down / up", self.datagram_rates()),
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
            (
                "load test CPU per bot-second",
                format!(
                    "{:.3} ms ({:.1} s over {:.0} bot-s; prediction {}{}, inputs per {})",
                    self.cpu_ms_per_bot_s,
                    self.cpu_s,
                    self.bot_seconds,
                    self.prediction,
                    if self.prediction == "none" {
                        ": pure load"
                    } else {
                        ""
                    },
                    self.input_rate
                ),
            ),
            (
                "server CPU per player-second",
                format!(
                    "{:.3} ms ({:.1} s over {:.0} player-s)",
                    self.server_cpu_ms_per_player_s, self.server_cpu_s, self.server_player_seconds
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A bot that got `snapshots` at 30 Hz, saw these round trips and
    /// received `down` bytes over 10 s.
    fn bot(name: &str, snapshots: u32, rtts: &[f64], down: u64) -> BotOutcome {
        let mut metrics = ClientMetrics::default();
        for k in 0..snapshots {
            let at = Duration::from_millis(u64::from(k) * 33);
            metrics.on_new_snapshot(at, f64::from(k) / 30.0);
        }
        for rtt in rtts {
            metrics.rtt_ms.record(*rtt);
        }
        metrics.bytes_down = down;
        BotOutcome {
            name: name.into(),
            connected: true,
            dropped: None,
            connect_error: None,
            played: Duration::from_secs(10),
            metrics,
            counters: ClientCounters::default(),
            snapshot_spacing: 1.0 / 30.0,
            datagrams_shed: 0,
        }
    }

    #[test]
    fn merged_parts_read_as_the_whole_run() {
        let bots = [
            bot("a", 300, &[1.0, 2.0, 3.0], 1_000),
            bot("b", 280, &[40.0, 41.0], 3_000),
            bot("c", 290, &[5.0; 20], 2_000),
        ];
        let whole = Report::from_outcomes(&bots, 12.0);
        let written = |r: &Report| -> Report {
            let json = serde_json::to_string(r).expect("writes");
            serde_json::from_str(&json).expect("reads back")
        };
        let parts = [
            written(&Report::from_outcomes(&bots[..1], 12.0)),
            written(&Report::from_outcomes(&bots[1..], 11.0)),
        ];
        let merged = Report::merge(&parts).expect("two parts");
        assert_eq!(merged.bots, 3);
        assert_eq!(merged.snapshots_received, whole.snapshots_received);
        assert_eq!(merged.snapshots_expected, whole.snapshots_expected);
        assert_eq!(merged.rtt_ms, whole.rtt_ms, "percentiles of all samples");
        assert_eq!(merged.worst_client_delivery, whole.worst_client_delivery);
        assert!((merged.bytes_down_per_s - whole.bytes_down_per_s).abs() < 1e-9);
        assert!((merged.delivery - whole.delivery).abs() < 1e-12);
        // An average of the parts' p99s would be (3 + 41) / 2 = 22 ms.
        assert!(merged.rtt_ms.p99 > 35.0, "{:?}", merged.rtt_ms);
        assert!(Report::merge(&[]).is_none());
    }

    /// A server that fell behind its snapshot rate sent fewer snapshots:
    /// that is not loss. Loss is what it sent and the bot never got.
    #[test]
    fn delivery_counts_against_what_the_server_sent() {
        // 150 of the 300 snapshots 10 s at 30 Hz call for, all received.
        let mut slow = bot("slow", 300, &[], 0);
        slow.metrics.snapshots_received = 150;
        slow.metrics.delivery.on_stats(10, 10);
        slow.metrics.delivery.on_stats(160, 160);
        // A server at its rate that lost 30 of 300 on the way.
        let mut lossy = bot("lossy", 300, &[], 0);
        lossy.metrics.delivery.on_stats(0, 0);
        lossy.metrics.delivery.on_stats(300, 270);

        let alone = Report::from_outcomes(std::slice::from_ref(&slow), 10.0);
        assert_eq!((alone.server_sent, alone.received_of_sent), (150, 150));
        assert_eq!(alone.delivery, 1.0);
        assert!((alone.rate_kept - 0.5).abs() < 0.01, "{}", alone.rate_kept);

        let both = Report::from_outcomes(&[slow, lossy], 10.0);
        assert_eq!((both.server_sent, both.received_of_sent), (450, 420));
        assert!((both.delivery - 420.0 / 450.0).abs() < 1e-12);
        assert!((both.worst_client_delivery - 0.9).abs() < 1e-12);
        assert!(
            both.table().contains("420 / 450 (93.33%"),
            "{}",
            both.table()
        );
    }

    /// With no stats message from the server, the snapshot rate stands in.
    #[test]
    fn without_the_servers_count_delivery_is_against_the_rate() {
        let report = Report::from_outcomes(&[bot("a", 300, &[], 0)], 10.0);
        assert_eq!(report.server_sent, 0);
        assert_eq!(report.delivery, report.rate_kept);
    }
}
