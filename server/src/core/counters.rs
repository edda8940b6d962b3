//! What the server has seen, counted for operators (`status`) and tests.

/// Every event the server counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub joins: u64,
    pub leaves: u64,
    pub refused: u64,
    pub timeouts: u64,
    pub datagrams_received: u64,
    pub datagrams_malformed: u64,
    pub datagrams_unexpected: u64,
    pub control_malformed: u64,
    pub inputs_applied: u64,
    pub snapshot_datagrams: u64,
    pub ticks: u64,
    pub tick_rate_changes: u64,
    /// `Hello` refusals by the connect-token check.
    pub tokens_missing: u64,
    pub tokens_invalid: u64,
    pub tokens_expired: u64,
    pub tokens_reused: u64,
    pub client_id_in_use: u64,
    /// Admin commands from sessions without the admin token.
    pub admin_refused: u64,
    /// Inputs dropped for a movement that is not finite or absurd.
    pub inputs_invalid: u64,
    /// Connections closed for flooding past a rate limit.
    pub flood_kicks: u64,
    /// Connections closed for sending too many malformed datagrams.
    pub garbage_kicks: u64,
    /// Connections closed for not completing `Hello` in time.
    pub hello_timeouts: u64,
    /// Snapshots the codec refused (a bug if ever non-zero): not sent.
    pub snapshots_unencodable: u64,
}

impl Counters {
    /// Every counter by name, for the operator's `status`.
    pub fn named(&self) -> [(&'static str, u64); 23] {
        [
            ("joins", self.joins),
            ("leaves", self.leaves),
            ("refused", self.refused),
            ("timeouts", self.timeouts),
            ("datagrams_received", self.datagrams_received),
            ("datagrams_malformed", self.datagrams_malformed),
            ("datagrams_unexpected", self.datagrams_unexpected),
            ("control_malformed", self.control_malformed),
            ("inputs_applied", self.inputs_applied),
            ("snapshot_datagrams", self.snapshot_datagrams),
            ("ticks", self.ticks),
            ("tick_rate_changes", self.tick_rate_changes),
            ("tokens_missing", self.tokens_missing),
            ("tokens_invalid", self.tokens_invalid),
            ("tokens_expired", self.tokens_expired),
            ("tokens_reused", self.tokens_reused),
            ("client_id_in_use", self.client_id_in_use),
            ("admin_refused", self.admin_refused),
            ("inputs_invalid", self.inputs_invalid),
            ("flood_kicks", self.flood_kicks),
            ("garbage_kicks", self.garbage_kicks),
            ("hello_timeouts", self.hello_timeouts),
            ("snapshots_unencodable", self.snapshots_unencodable),
        ]
    }
}
