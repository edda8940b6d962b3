//! One connected client, from connection to close: what it has sent (its
//! control stream's frames, its inputs by tick) checked against its budgets,
//! and what it holds of the world.

use std::collections::BTreeMap;
use std::time::Duration;

use quiver_physics::ParticleId;
use quiver_protocol::ProtocolError;
use quiver_protocol::avatar::AvatarControl;
use quiver_protocol::control::MAX_CLIENT_CONTROL_FRAME;
use quiver_protocol::datagram::{self, ClientDatagram, Input};
use quiver_protocol::framing::FrameDecoder;

use super::limits::{Overrun, RateLimits, SessionLimits};
use super::priority::ClientView;

/// Inputs further ahead of the server than this many ticks are ignored.
pub const INPUT_WINDOW: u64 = 128;

/// Largest movement component accepted from a client: a movement is a
/// direction of length at most 1, so anything beyond this is not an input.
pub const MAX_MOVEMENT: f32 = 1e3;

/// An input whose movement the world may see (after clamping to length 1).
fn is_plausible(input: &Input) -> bool {
    input
        .movement
        .iter()
        .all(|m| m.is_finite() && m.abs() <= MAX_MOVEMENT)
}

/// The server's handle for a connection.
pub type ClientId = u32;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Connected; waiting for `Hello`.
    Connecting,
    /// Welcomed; has an avatar.
    Playing,
}

#[derive(Debug)]
pub struct Session {
    pub id: ClientId,
    pub phase: Phase,
    pub name: String,
    pub admin: bool,
    /// The client id its connect token admitted (servers with a secret).
    pub token_client_id: Option<u64>,
    pub avatar: Option<ParticleId>,
    pub control: AvatarControl,
    /// Inputs waiting for the tick they name.
    pub pending: BTreeMap<u64, Input>,
    /// The newest input received (by sequence).
    pub newest: Option<Input>,
    /// The newest input sequence applied to the world.
    pub last_applied: u32,
    pub last_heard: Duration,
    /// When the transport connection opened (a `Hello` is due soon after).
    pub connected_at: Duration,
    pub ack_snapshot_tick: u64,
    /// Bits this client may still be sent under `client_kbps` (negative: in
    /// debt after a large snapshot; it waits until the debt is paid).
    pub budget_bits: f64,
    pub max_datagram: usize,
    /// Snapshot datagrams queued for it so far (its stats messages carry
    /// the count, so a load test can tell loss on the way from a server
    /// that sent less).
    pub snapshot_datagrams: u64,
    /// What it holds and how urgently it needs the rest (budgeted or
    /// interest-limited snapshots).
    pub view: ClientView,
    pub decoder: FrameDecoder,
    pub limits: SessionLimits,
    /// The tick of each snapshot period its snapshot goes on (per-client
    /// snapshots; `None` until the next step gives it one: [`super::stagger`]).
    pub snapshot_phase: Option<u32>,
    /// Not heard from for [`super::snapshots::QUIET_AFTER`] at the last
    /// tick: its link or the client stalled, and it is sent only a probe
    /// now and then ([`super::snapshots::PROBE_PERIODS`]).
    pub quiet: bool,
}

/// What a batch of control-stream bytes held.
#[derive(Debug, Default)]
pub struct StreamFrames {
    /// Every whole frame, in order.
    pub frames: Vec<Vec<u8>>,
    /// The stream is broken after those frames.
    pub broken: Option<ProtocolError>,
}

/// What became of one datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Received {
    /// Inputs filed; this many were dropped as implausible.
    Inputs { invalid: u64 },
    /// Over the connection's budget: it is to be closed.
    Flood(Overrun),
    /// A datagram before `Welcome`: dropped.
    Unexpected,
    /// It did not decode; with `Some`, one too many of those.
    Malformed(Option<Overrun>),
}

/// A welcomed session's identity, as `Hello` established it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entry {
    pub name: String,
    pub admin: bool,
    /// The client id its connect token admitted (servers with a secret).
    pub token_client_id: Option<u64>,
}

impl Session {
    pub fn new(id: ClientId, now: Duration, max_datagram: usize, limits: RateLimits) -> Self {
        Self {
            id,
            phase: Phase::Connecting,
            name: String::new(),
            admin: false,
            token_client_id: None,
            avatar: None,
            control: AvatarControl::default(),
            pending: BTreeMap::new(),
            newest: None,
            last_applied: 0,
            last_heard: now,
            connected_at: now,
            ack_snapshot_tick: 0,
            budget_bits: 0.0,
            max_datagram,
            snapshot_datagrams: 0,
            view: ClientView::default(),
            decoder: FrameDecoder::new(MAX_CLIENT_CONTROL_FRAME),
            limits: SessionLimits::new(limits, now),
            snapshot_phase: None,
            quiet: false,
        }
    }

    /// Bytes of the control stream at `now`: counted against the byte
    /// budget (an overrun is returned and nothing is read), then split into
    /// frames.
    pub fn receive_stream(&mut self, now: Duration, bytes: &[u8]) -> Result<StreamFrames, Overrun> {
        self.last_heard = now;
        self.limits.stream(now, bytes.len())?;
        self.decoder.push(bytes);
        let mut received = StreamFrames::default();
        loop {
            match self.decoder.next_frame() {
                Ok(Some(frame)) => received.frames.push(frame),
                Ok(None) => break,
                Err(e) => {
                    received.broken = Some(e);
                    break;
                }
            }
        }
        Ok(received)
    }

    /// One datagram at `now`, when the server is at `server_tick`: counted
    /// against the budgets, then decoded and its inputs filed.
    pub fn receive_datagram(&mut self, now: Duration, bytes: &[u8], server_tick: u64) -> Received {
        self.last_heard = now;
        if let Err(overrun) = self.limits.datagram(now, bytes.len()) {
            return Received::Flood(overrun);
        }
        if self.phase != Phase::Playing {
            return Received::Unexpected;
        }
        match datagram::decode_client(bytes) {
            Ok(ClientDatagram::Input {
                inputs,
                ack_snapshot_tick,
            }) => {
                self.ack_snapshot_tick = self
                    .ack_snapshot_tick
                    .max(ack_snapshot_tick.min(server_tick));
                Received::Inputs {
                    invalid: self.receive_inputs(&inputs, server_tick),
                }
            }
            Err(_) => Received::Malformed(self.limits.malformed(now).err()),
        }
    }

    /// Welcomed as `entry`, playing `avatar`.
    pub fn join(&mut self, entry: Entry, avatar: ParticleId) {
        self.phase = Phase::Playing;
        self.name = entry.name;
        self.admin = entry.admin;
        self.token_client_id = entry.token_client_id;
        self.avatar = Some(avatar);
    }

    /// Files received inputs (newest first, repeated across datagrams):
    /// duplicates and inputs already applied are dropped, and so are inputs
    /// with a movement that is not finite or absurdly long (returns how many).
    pub fn receive_inputs(&mut self, inputs: &[Input], server_tick: u64) -> u64 {
        let mut invalid = 0;
        for input in inputs {
            if !is_plausible(input) {
                invalid += 1;
                continue;
            }
            if input.sequence == 0 || input.sequence <= self.last_applied {
                continue;
            }
            if self.newest.is_none_or(|n| input.sequence > n.sequence) {
                self.newest = Some(*input);
            }
            if input.tick > server_tick && input.tick <= server_tick + INPUT_WINDOW {
                self.pending.entry(input.tick).or_insert(*input);
            }
        }
        invalid
    }

    /// The input for `tick`: the one that names it if it arrived in time,
    /// else the newest received.
    pub fn input_for(&mut self, tick: u64) -> Option<Input> {
        let scheduled = self.pending.remove(&tick);
        // Inputs for ticks already past are no longer useful as scheduled ones.
        while let Some((&first, _)) = self.pending.first_key_value() {
            if first > tick {
                break;
            }
            self.pending.remove(&first);
        }
        let chosen = scheduled.or(self.newest)?;
        self.last_applied = self.last_applied.max(chosen.sequence);
        Some(chosen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(sequence: u32, tick: u64, x: f32) -> Input {
        Input {
            sequence,
            tick,
            movement: [x, 0.0, 0.0],
            jump: false,
            grab: false,
        }
    }

    /// Datagrams at the snapshot rate overlap: each carries the newest eight
    /// inputs, two of them new. Every tick's input is applied once, the first
    /// copy received, whatever order and repetition the copies arrive in.
    #[test]
    fn overlapping_datagrams_give_each_tick_its_input_once() {
        let mut session = Session::new(1, Duration::ZERO, 1200, RateLimits::default());
        let inputs: Vec<Input> = (1..=12)
            .map(|s| input(s, 100 + u64::from(s), 0.1))
            .collect();
        // Newest first, two new per datagram; the second one arrives twice and
        // before the first.
        let datagram = |newest: usize| -> Vec<Input> {
            inputs[newest.saturating_sub(8)..newest]
                .iter()
                .rev()
                .copied()
                .collect()
        };
        for newest in [4, 2, 4, 6, 8, 10, 12] {
            session.receive_inputs(&datagram(newest), 100);
        }
        // A late copy naming a filed tick with other contents is not taken.
        session.receive_inputs(&[input(5, 105, 0.9)], 100);
        let applied: Vec<u32> = (101..=112)
            .map(|tick| session.input_for(tick).expect("an input").sequence)
            .collect();
        assert_eq!(applied, (1..=12).collect::<Vec<u32>>());
        assert_eq!(session.pending.len(), 0);
        // Repeats of applied inputs are dropped on arrival.
        session.receive_inputs(&datagram(12), 112);
        assert!(session.pending.is_empty());
    }
}
