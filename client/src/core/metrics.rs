//! What a client measures about its session, for bots, load tests and the
//! netcode quality figures: traffic, snapshot delivery and spacing, round
//! trips, prediction errors and corrections.

use std::time::Duration;

use quiver_protocol::stats::Histogram;

/// A reconciliation error above this is a *correction* a player could see (m).
pub const VISIBLE_CORRECTION: f64 = 0.01;
/// Errors are judged against this bound once the session warmed up (m).
pub const PREDICTION_ERROR_LIMIT: f64 = 0.1;
/// How long after joining errors start to count for the bound above.
pub const WARM_UP: Duration = Duration::from_secs(2);

/// Counters and distributions of one client.
#[derive(Clone, Debug, Default)]
pub struct ClientMetrics {
    /// Bytes of datagrams and stream data received and sent.
    pub bytes_down: u64,
    pub bytes_up: u64,
    /// Of `bytes_down`, the snapshot datagrams' (what the server's
    /// `--client-kbps` budget counts; the rest is the control stream, the
    /// `Welcome` with the scene above all).
    pub snapshot_bytes_down: u64,
    /// When the `Welcome` arrived.
    pub playing_since: Option<Duration>,
    /// Snapshot ticks of which at least one part arrived.
    pub snapshots_received: u64,
    first_snapshot_time: Option<f64>,
    newest_snapshot_time: Option<f64>,
    /// The server time when the session's play ended (see
    /// [`ClientMetrics::end_play`]): snapshots due up to then count as
    /// expected even if none of them arrived.
    play_ended_at: Option<f64>,
    newest_arrival: Option<Duration>,
    /// Time between arrivals of successive new snapshots (ms).
    pub snapshot_interval_ms: Histogram,
    /// Round-trip samples (ms).
    pub rtt_ms: Histogram,
    /// |predicted - server| at each reconciled snapshot (m).
    pub prediction_error_m: Histogram,
    /// Reconciliations whose error exceeded [`VISIBLE_CORRECTION`].
    pub corrections: u64,
    /// The largest reconciliation error after [`WARM_UP`] (m).
    pub largest_error_after_warm_up: f64,
    /// The longest time the error stayed above [`PREDICTION_ERROR_LIMIT`]
    /// after warm-up (s).
    pub longest_error_run: f64,
    error_run_start: Option<Duration>,
    /// Reconciliations with the server's snapshots and the ticks they
    /// replayed (what prediction costs beyond the ticks themselves).
    pub reconciliations: u64,
    pub ticks_replayed: u64,
    /// Snapshots that confirmed the prediction (no rewind needed).
    pub predictions_confirmed: u64,
    /// Reconciliations put off because the replay budget was spent.
    pub reconciliations_deferred: u64,
    /// Inputs the server applied after their tick (it used an older one).
    pub inputs_late: u64,
    /// The server's own tick time from its stats messages: each message's
    /// median, and the largest p99 any message gave (ms).
    pub server_tick_ms_p50: Histogram,
    pub server_tick_ms_p99_max: f64,
    /// The server's process CPU over this session, from its stats messages.
    pub server_cpu: ServerCpu,
    /// The snapshot datagrams the server queued for this client against
    /// those that arrived, from its stats messages.
    pub delivery: Delivery,
    /// Why prediction is off, when it was asked for and could not start.
    pub prediction_unavailable: Option<String>,
}

/// The server's CPU time between the first and the newest stats message
/// this client got, and the player-seconds the server hosted meanwhile (each
/// message's player count held until the next): their ratio is the server's
/// CPU per player-second.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ServerCpu {
    first_cpu_s: Option<f64>,
    /// When the newest message came and the players it counted.
    newest: Option<(Duration, u32)>,
    /// CPU seconds of the server's process over the window.
    pub cpu_s: f64,
    pub player_seconds: f64,
}

impl ServerCpu {
    /// A stats message at `now`: `clients` players, `cpu_s` of CPU so far.
    pub fn on_stats(&mut self, now: Duration, clients: u32, cpu_s: f64) {
        if !cpu_s.is_finite() {
            return;
        }
        let first = *self.first_cpu_s.get_or_insert(cpu_s);
        if let Some((at, players)) = self.newest {
            self.player_seconds += f64::from(players) * now.saturating_sub(at).as_secs_f64();
        }
        self.newest = Some((now, clients));
        self.cpu_s = (cpu_s - first).max(0.0);
    }

    /// Milliseconds of server CPU per player-second (0 before two messages).
    pub fn ms_per_player_s(&self) -> f64 {
        if self.player_seconds > 0.0 {
            self.cpu_s * 1e3 / self.player_seconds
        } else {
            0.0
        }
    }
}

/// Snapshot datagrams the server says it queued for this client, and those
/// that arrived, between the first and the newest stats message. Datagrams
/// in flight at either end of the window roughly cancel, so
/// `received / sent` is the loss on the way whatever rate the server kept
/// (a server that falls behind its snapshot rate sends less, and that is not
/// loss).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Delivery {
    /// The counts at the first stats message.
    first: Option<(u64, u64)>,
    pub sent: u64,
    pub received: u64,
}

impl Delivery {
    /// A stats message: the server had queued `sent` so far, and `received`
    /// had arrived.
    pub fn on_stats(&mut self, sent: u64, received: u64) {
        let (sent_before, received_before) = *self.first.get_or_insert((sent, received));
        self.sent = sent.saturating_sub(sent_before);
        self.received = received.saturating_sub(received_before);
    }

    /// `received / sent` (at most 1), or `None` before any was sent.
    pub fn ratio(&self) -> Option<f64> {
        (self.sent > 0).then(|| self.received.min(self.sent) as f64 / self.sent as f64)
    }
}

impl ClientMetrics {
    /// A stats message of the server's, at `now`.
    pub(crate) fn on_stats(
        &mut self,
        now: Duration,
        tick_ms_p50: f64,
        tick_ms_p99: f64,
        clients: u32,
        process_cpu_s: Option<f64>,
    ) {
        if tick_ms_p50.is_finite() && tick_ms_p99.is_finite() {
            self.server_tick_ms_p50.record(tick_ms_p50);
            self.server_tick_ms_p99_max = self.server_tick_ms_p99_max.max(tick_ms_p99);
        }
        if let Some(cpu) = process_cpu_s {
            self.server_cpu.on_stats(now, clients, cpu);
        }
    }

    pub(crate) fn on_new_snapshot(&mut self, now: Duration, server_time: f64) {
        self.snapshots_received += 1;
        if self.first_snapshot_time.is_none_or(|t| server_time < t) {
            self.first_snapshot_time = Some(server_time);
        }
        if self.newest_snapshot_time.is_none_or(|t| server_time > t) {
            if let Some(last) = self.newest_arrival {
                let gap = now.saturating_sub(last).as_secs_f64() * 1e3;
                self.snapshot_interval_ms.record(gap);
            }
            self.newest_arrival = Some(now);
            self.newest_snapshot_time = Some(server_time);
        }
    }

    /// Snapshots the server sent from the first received to the newest
    /// received or the end of play, whichever is later, at one every
    /// `spacing` seconds of server time. (Counting only to the newest arrival
    /// would call a client that stopped receiving fully served.)
    pub fn snapshots_expected(&self, spacing: f64) -> u64 {
        match (self.first_snapshot_time, self.newest_snapshot_time) {
            (Some(first), Some(newest)) if spacing > 0.0 => {
                let to_newest = ((newest - first) / spacing).round();
                // Only whole intervals after the newest arrival were due.
                let to_end = self
                    .play_ended_at
                    .map_or(0.0, |end| ((end - first) / spacing).floor());
                to_newest.max(to_end) as u64 + 1
            }
            _ => 0,
        }
    }

    /// Notes the server time (as the client estimates it) when play ended.
    pub fn end_play(&mut self, server_time: f64) {
        if server_time.is_finite() {
            self.play_ended_at = Some(server_time);
        }
    }

    pub(crate) fn on_reconciled(&mut self, now: Duration, error: f64) {
        self.prediction_error_m.record(error);
        if error > VISIBLE_CORRECTION {
            self.corrections += 1;
        }
        let warm = self
            .playing_since
            .is_some_and(|since| now.saturating_sub(since) >= WARM_UP);
        if !warm {
            return;
        }
        self.largest_error_after_warm_up = self.largest_error_after_warm_up.max(error);
        if error > PREDICTION_ERROR_LIMIT {
            let start = *self.error_run_start.get_or_insert(now);
            self.longest_error_run = self
                .longest_error_run
                .max(now.saturating_sub(start).as_secs_f64());
        } else {
            self.error_run_start = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_snapshots_count_the_gaps() {
        let mut m = ClientMetrics::default();
        m.on_new_snapshot(Duration::ZERO, 1.0);
        m.on_new_snapshot(Duration::from_millis(100), 1.1);
        // 1.2 .. 1.4 lost
        m.on_new_snapshot(Duration::from_millis(500), 1.5);
        assert_eq!(m.snapshots_received, 3);
        assert_eq!(m.snapshots_expected(0.1), 6);
        assert_eq!(m.snapshot_interval_ms.count(), 2);
        // Nothing arrived in the last half second of play: those count too.
        m.end_play(2.0);
        assert_eq!(m.snapshots_expected(0.1), 11);
    }

    #[test]
    fn an_error_run_is_timed_after_warm_up_only() {
        let mut m = ClientMetrics {
            playing_since: Some(Duration::ZERO),
            ..ClientMetrics::default()
        };
        m.on_reconciled(Duration::from_millis(500), 1.0);
        assert_eq!(m.largest_error_after_warm_up, 0.0);
        assert_eq!(m.corrections, 1);
        m.on_reconciled(Duration::from_millis(3000), 0.2);
        m.on_reconciled(Duration::from_millis(3300), 0.3);
        m.on_reconciled(Duration::from_millis(3400), 0.0);
        m.on_reconciled(Duration::from_millis(3500), 0.2);
        assert!((m.longest_error_run - 0.3).abs() < 1e-9);
        assert!((m.largest_error_after_warm_up - 0.3).abs() < 1e-9);
    }

    #[test]
    fn server_cpu_is_divided_by_the_players_held_between_messages() {
        let mut cpu = ServerCpu::default();
        let s = Duration::from_secs;
        cpu.on_stats(s(10), 100, 5.0);
        assert_eq!(cpu.ms_per_player_s(), 0.0, "one message is no window");
        // 100 players for 1 s, then 200 for 2 s: 500 player-seconds, 2 s CPU.
        cpu.on_stats(s(11), 200, 5.5);
        cpu.on_stats(s(13), 0, 7.0);
        cpu.on_stats(s(14), 0, f64::NAN);
        assert!((cpu.player_seconds - 500.0).abs() < 1e-9);
        assert!((cpu.cpu_s - 2.0).abs() < 1e-9);
        assert!((cpu.ms_per_player_s() - 4.0).abs() < 1e-9);
    }
}
