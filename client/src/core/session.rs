//! What a client session is beyond its parts: where it is
//! ([`ClientPhase`]), how it behaves beyond the protocol ([`ClientOptions`])
//! and what it has counted ([`ClientCounters`]).

use std::time::Duration;

use super::lead::InputRate;
use super::prediction::PredictionScope;
use super::{SmoothingConfig, replay_budget};

/// Where the session is.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientPhase {
    /// `Hello` sent, waiting for `Welcome`.
    Joining,
    Playing,
    /// Kicked, told bye, or broken; the reason.
    Closed(String),
}

/// What the client has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClientCounters {
    pub snapshot_datagrams: u64,
    pub snapshots_complete: u64,
    pub datagrams_malformed: u64,
    pub inputs_sent: u64,
    /// Datagrams carrying them (fewer than inputs at [`InputRate::Snapshot`]).
    pub input_datagrams: u64,
    pub tick_rate_changes: u64,
}

/// How a client behaves beyond the protocol.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClientOptions {
    /// Predict the own avatar (`None`: show it interpolated like the rest).
    pub prediction: Option<PredictionScope>,
    pub smoothing: SmoothingConfig,
    /// How often the round-trip time is probed.
    pub ping_interval: Duration,
    /// Extra lead of inputs beyond half the round trip and the jitter (s).
    pub input_margin: f64,
    /// Simulated seconds of replay allowed per second (see
    /// [`replay_budget`]): a game client's default is generous; bots that
    /// share a core by the hundred use [`replay_budget::BOT_REPLAY_SPEED`].
    pub replay_speed: f64,
    /// Input datagrams every tick or once per snapshot ([`InputRate`]).
    pub input_rate: InputRate,
}

impl Default for ClientOptions {
    fn default() -> Self {
        Self {
            prediction: Some(PredictionScope::Scene),
            smoothing: SmoothingConfig::default(),
            ping_interval: Duration::from_millis(500),
            input_margin: 0.005,
            replay_speed: replay_budget::REPLAY_SPEED,
            input_rate: InputRate::Tick,
        }
    }
}
