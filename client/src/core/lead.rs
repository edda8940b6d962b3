//! The input lead: how far ahead of the server's clock this client sends its
//! inputs, and the inputs it sent.
//!
//! An input must reach the server before its tick runs: it is sent for the
//! tick at the newest snapshot's time plus a whole round trip (down to here,
//! back up), plus the jitter, a margin, and an extra that grows each time
//! the server reports it applied an older input than the one sent for a
//! tick (a late input) and decays while none are. The lead follows that
//! wanted figure slowly (the predicted clock runs a little faster or
//! slower), so a new round-trip or jitter figure never moves the avatar in
//! time.
//!
//! The inputs sent are kept once, oldest first: the newest
//! [`INPUT_HISTORY`] of them go in every input datagram (newest first, so a
//! lost datagram costs nothing), and all of them are what prediction replays
//! and late inputs are judged by.
//!
//! How often a datagram goes is the [`InputRate`]: every tick (the lowest
//! latency from a key press to the server), or once per snapshot with the
//! inputs of the ticks up to the next datagram filed ahead from the same
//! controls (half the datagrams at 60 Hz ticks and 30 Hz snapshots; each
//! input still rides in [`INPUT_HISTORY`]` / 2` datagrams, and the server
//! keeps the first copy of each tick's input it gets). An input's second
//! copy then goes a datagram interval after its first, not a tick, so the
//! caller adds that interval less one tick to the lead's margin: a lost
//! datagram makes an input late no more often than at the tick rate.

use std::collections::VecDeque;
use std::time::Duration;

use quiver_protocol::ProtocolError;
use quiver_protocol::datagram::{self, ClientDatagram, INPUT_HISTORY, Input};

use super::interpolation;
use super::timesync::TimeSync;
use super::update::{Controls, snapshot_spacing};

/// Most ticks one `update` sends or predicts to catch up; beyond it the
/// client skips ahead (after a stall) instead of spiralling.
pub const MAX_CATCH_UP: u64 = 16;
/// The most inputs run ahead of the newest snapshot (s): past it a stalled or
/// overloaded client would replay ever more ticks per snapshot.
pub const MAX_LEAD: f64 = 0.4;
/// Sent inputs kept for replay.
const MAX_SENT: usize = 256;
/// How fast the input lead may grow (seconds per second); it shrinks at
/// [`interpolation::MAX_WARP`].
const LEAD_GROWTH: f64 = 0.1;
/// Extra input lead added per late input, and its ceiling (s).
const LATE_STEP: f64 = 0.004;
const MAX_LATE_EXTRA: f64 = 0.1;

/// How often a client sends its input datagram.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum InputRate {
    /// One datagram per server tick: a game client, whose controls change
    /// from frame to frame.
    #[default]
    Tick,
    /// One datagram per snapshot interval carrying the inputs up to the next
    /// one: bots and load tests, where a datagram fewer per tick is CPU on
    /// both sides.
    Snapshot,
}

impl InputRate {
    /// The rate's name, as flags and reports spell it.
    pub fn name(self) -> &'static str {
        match self {
            InputRate::Tick => "tick",
            InputRate::Snapshot => "snapshot",
        }
    }

    /// Ticks one datagram covers at `snapshot_hz` snapshots and a `dt`
    /// step (at least 1, at most half the history, so every input is
    /// repeated in a second datagram).
    pub fn ticks_per_datagram(self, snapshot_hz: u32, dt: f64) -> u64 {
        match self {
            InputRate::Tick => 1,
            InputRate::Snapshot if dt > 0.0 => {
                let per_snapshot = (snapshot_spacing(snapshot_hz, dt) / dt).round() as u64;
                per_snapshot.clamp(1, INPUT_HISTORY as u64 / 2)
            }
            InputRate::Snapshot => 1,
        }
    }
}

#[derive(Debug)]
pub struct InputLead {
    next_sequence: u32,
    /// Inputs sent, oldest first.
    sent: VecDeque<Input>,
    /// Whether `sent`'s ticks rise strictly (as the frames file them; a
    /// caller's own `send_input` may not): then an input is found by
    /// bisection. PERF: it is looked up for every tick predicted or
    /// replayed, near the newest end of up to [`MAX_SENT`].
    rising: bool,
    /// The newest tick an input was sent for on the way to a frame's target.
    input_tick: u64,
    /// Input lead added after late inputs (s).
    late_extra: f64,
    /// The input lead in use (s).
    lead: Option<f64>,
    /// How far past its last predicted tick the avatar is shown (s).
    predicted_ahead: f64,
}

impl Default for InputLead {
    fn default() -> Self {
        Self {
            next_sequence: 1,
            sent: VecDeque::new(),
            rising: true,
            input_tick: 0,
            late_extra: 0.0,
            lead: None,
            predicted_ahead: 0.0,
        }
    }
}

impl InputLead {
    /// Play starts at the `Welcome`'s `tick`: inputs go from the next one.
    pub fn start(&mut self, tick: u64) {
        self.input_tick = tick;
    }

    /// A new input for `tick`, numbered and kept.
    pub fn file(&mut self, tick: u64, movement: [f32; 3], jump: bool, grab: bool) -> Input {
        let sequence = self.next_sequence;
        self.next_sequence = self.next_sequence.wrapping_add(1).max(1);
        let input = Input {
            sequence,
            tick,
            movement,
            jump,
            grab,
        };
        self.rising &= self.sent.back().is_none_or(|last| last.tick < tick);
        self.sent.push_back(input);
        while self.sent.len() > MAX_SENT {
            self.sent.pop_front();
        }
        input
    }

    /// The input datagram: the newest inputs, newest first, and the newest
    /// snapshot tick acknowledged.
    pub fn datagram(&self, ack_snapshot_tick: u64) -> Result<Vec<u8>, ProtocolError> {
        datagram::encode_client(&ClientDatagram::Input {
            inputs: self
                .sent
                .iter()
                .rev()
                .take(INPUT_HISTORY)
                .copied()
                .collect(),
            ack_snapshot_tick,
        })
    }

    /// The first input sent for `tick`.
    pub fn input_for(&self, tick: u64) -> Option<Input> {
        if self.rising {
            let at = self.sent.partition_point(|i| i.tick < tick);
            return self.sent.get(at).filter(|i| i.tick == tick).copied();
        }
        self.sent.iter().find(|i| i.tick == tick).copied()
    }

    /// Part 0 of snapshot `tick` says the server applied input `ack_input`
    /// last: whether the one this client sent for that tick was late (then
    /// the lead grows a step; otherwise the extra decays).
    pub fn check_ack(&mut self, tick: u64, ack_input: u32) -> bool {
        if ack_input == 0 {
            return false;
        }
        let late = self.input_for(tick).is_some_and(|i| i.sequence > ack_input);
        if late {
            self.late_extra = (self.late_extra + LATE_STEP).min(MAX_LATE_EXTRA);
        } else {
            self.late_extra = (self.late_extra - LATE_STEP / 64.0).max(0.0);
        }
        late
    }

    /// This frame's lead at `now`, `elapsed` after the last frame, with the
    /// snapshot lateness `jitter` and a `margin` (s): the tick inputs are
    /// due up to. `None` until the clock is synced.
    pub fn aim(
        &mut self,
        sync: &TimeSync,
        now: Duration,
        jitter: f64,
        margin: f64,
        elapsed: f64,
    ) -> Option<u64> {
        let arrival = sync.arrival_time(now)?;
        let wanted = (sync.rtt() + jitter.max(sync.dt()) + margin + self.late_extra).min(MAX_LEAD);
        let lead = match self.lead {
            None => wanted,
            Some(lead) => {
                let grow = elapsed * LEAD_GROWTH;
                let shrink = elapsed * interpolation::MAX_WARP;
                lead + (wanted - lead).clamp(-shrink, grow)
            }
        };
        self.lead = Some(lead);
        let exact = sync.tick_at(arrival + lead).max(0.0);
        // Ticks are whole; frames are not. The avatar is shown this far past
        // its last predicted tick (extrapolated with its velocity), so its
        // motion is smooth at any frame rate.
        self.predicted_ahead = (exact - exact.floor()) * sync.dt();
        Some(exact.floor() as u64)
    }

    /// The next tick to send an input for on the way to `target`, after a
    /// stall no more than [`MAX_CATCH_UP`] behind it.
    pub fn next_due(&mut self, target: u64) -> Option<u64> {
        if target > self.input_tick + MAX_CATCH_UP {
            self.input_tick = target - 1;
        }
        (self.input_tick < target).then_some(self.input_tick + 1)
    }

    /// Files the inputs of every tick due up to `target` and, when one fell
    /// due, those of the `per_datagram - 1` ticks beyond it, all from
    /// `controls`. Returns how many it filed and their datagrams (one per
    /// `per_datagram` filed and one for the rest, acknowledging snapshot
    /// `ack`): at the tick rate every input goes out the moment it is due,
    /// and a catch-up after a stall spreads its inputs over as many
    /// datagrams as the ticks it covers would have sent.
    pub fn file_due(
        &mut self,
        target: u64,
        per_datagram: u64,
        controls: Controls,
        ack: u64,
    ) -> Result<(u64, Vec<Vec<u8>>), ProtocolError> {
        let mut datagrams = Vec::new();
        if self.next_due(target).is_none() {
            return Ok((0, datagrams));
        }
        let per_datagram = per_datagram.clamp(1, INPUT_HISTORY as u64);
        let through = target + per_datagram - 1;
        let (mut filed, mut unsent) = (0, 0);
        while let Some(tick) = self.next_due(through) {
            self.file(tick, controls.movement, controls.jump, controls.grab);
            self.sent_up_to(tick);
            filed += 1;
            unsent += 1;
            if unsent == per_datagram {
                datagrams.push(self.datagram(ack)?);
                unsent = 0;
            }
        }
        if unsent > 0 {
            datagrams.push(self.datagram(ack)?);
        }
        Ok((filed, datagrams))
    }

    /// The input for `tick` (from [`InputLead::next_due`]) went out.
    pub fn sent_up_to(&mut self, tick: u64) {
        self.input_tick = tick;
    }

    /// How far past `predicted_tick` the avatar is shown (s): the frame's
    /// fraction of a tick once the prediction has caught up with the inputs.
    pub fn shown_ahead(&self, predicted_tick: u64) -> f64 {
        if predicted_tick >= self.input_tick {
            self.predicted_ahead
        } else {
            0.0
        }
    }

    /// The lead in use (s), once playing and synced.
    pub fn lead(&self) -> Option<f64> {
        self.lead
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded_inputs(bytes: &[u8]) -> Vec<Input> {
        match datagram::decode_client(bytes).expect("our own datagram") {
            ClientDatagram::Input { inputs, .. } => inputs,
        }
    }

    /// What `input_for` promises: the first input sent for the tick.
    fn first_sent(lead: &InputLead, tick: u64) -> Option<Input> {
        lead.sent.iter().find(|i| i.tick == tick).copied()
    }

    #[test]
    fn an_input_is_found_by_its_tick_with_gaps_evictions_and_repeats() {
        let mut lead = InputLead::default();
        // Rising with gaps, past MAX_SENT so that the oldest go.
        let mut tick = 5;
        for k in 0..(MAX_SENT as u64 + 40) {
            tick += 1 + k % 3;
            lead.file(tick, [k as f32, 0.0, 0.0], false, false);
        }
        for t in 0..=tick + 2 {
            assert_eq!(lead.input_for(t), first_sent(&lead, t), "tick {t}");
        }
        assert!(lead.input_for(tick).is_some());
        assert!(lead.input_for(6).is_none(), "evicted");
        // A caller's own input for a tick already sent: the first one stays.
        let again = lead.sent[lead.sent.len() - 3].tick;
        lead.file(again, [9.0, 9.0, 9.0], true, false);
        for t in 0..=tick + 2 {
            assert_eq!(lead.input_for(t), first_sent(&lead, t), "tick {t}");
        }
        assert_ne!(
            lead.input_for(again).map(|i| i.movement),
            Some([9.0, 9.0, 9.0])
        );
    }

    #[test]
    fn the_datagram_repeats_the_newest_inputs_newest_first() {
        let mut lead = InputLead::default();
        for tick in 1..=20 {
            lead.file(tick, [0.0; 3], false, false);
        }
        let inputs = decoded_inputs(&lead.datagram(7).expect("encodes"));
        let ticks: Vec<u64> = inputs.iter().map(|i| i.tick).collect();
        let expected: Vec<u64> = (1..=20).rev().take(INPUT_HISTORY).collect();
        assert_eq!(ticks, expected);
        assert_eq!(inputs[0].sequence, 20);
        // Every input sent is still there for replay.
        assert_eq!(lead.input_for(1).map(|i| i.sequence), Some(1));
    }

    #[test]
    fn an_input_applied_after_its_tick_is_late() {
        let mut lead = InputLead::default();
        lead.file(9, [0.0; 3], false, false);
        let sent = lead.file(10, [1.0, 0.0, 0.0], false, false);
        assert!(!lead.check_ack(10, 0), "no ack says nothing");
        assert!(!lead.check_ack(10, sent.sequence), "applied in time");
        assert!(
            lead.check_ack(10, sent.sequence - 1),
            "an older one was applied"
        );
        assert!(!lead.check_ack(11, 1), "no input was sent for tick 11");
    }

    #[test]
    fn due_inputs_are_filed_ahead_and_sent_in_one_datagram() {
        let mut lead = InputLead::default();
        lead.start(10);
        let controls = Controls::default();
        let (filed, datagrams) = lead.file_due(11, 2, controls, 0).expect("encodes");
        assert_eq!((filed, datagrams.len()), (2, 1));
        assert_eq!(decoded_inputs(&datagrams[0])[0].tick, 12, "one tick ahead");
        // Nothing new is due until the target passes what was filed.
        assert_eq!(lead.file_due(12, 2, controls, 0).expect("encodes").0, 0);
        // A catch-up sends a datagram per two ticks and one for the rest.
        let (filed, datagrams) = lead.file_due(16, 2, controls, 0).expect("encodes");
        assert_eq!((filed, datagrams.len()), (5, 3));
        assert_eq!(decoded_inputs(&datagrams[2])[0].tick, 17);
        // At the tick rate each tick's input has its datagram.
        let (filed, datagrams) = lead.file_due(20, 1, controls, 0).expect("encodes");
        assert_eq!((filed, datagrams.len()), (3, 3));
        let newest: Vec<u64> = datagrams
            .iter()
            .map(|d| decoded_inputs(d)[0].tick)
            .collect();
        assert_eq!(newest, [18, 19, 20]);
    }

    #[test]
    fn a_snapshot_rate_datagram_covers_half_the_history_at_most() {
        let dt = 1.0 / 60.0;
        assert_eq!(InputRate::Tick.ticks_per_datagram(30, dt), 1);
        assert_eq!(InputRate::Snapshot.ticks_per_datagram(30, dt), 2);
        assert_eq!(InputRate::Snapshot.ticks_per_datagram(60, dt), 1);
        assert_eq!(InputRate::Snapshot.ticks_per_datagram(30, 0.0), 1);
        assert_eq!(
            InputRate::Snapshot.ticks_per_datagram(1, dt),
            INPUT_HISTORY as u64 / 2
        );
    }

    #[test]
    fn after_a_stall_inputs_resume_near_the_target() {
        let mut lead = InputLead::default();
        lead.start(5);
        assert_eq!(lead.next_due(7), Some(6));
        lead.sent_up_to(6);
        assert_eq!(lead.next_due(7), Some(7));
        lead.sent_up_to(7);
        assert_eq!(lead.next_due(7), None);
        // Far behind: only the target's own tick is still worth sending.
        assert_eq!(lead.next_due(1000), Some(1000));
    }
}
