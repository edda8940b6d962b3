//! Snapshots chosen per client (under `client_kbps` or an interest radius):
//! each client gets the entities its priority accumulator picks
//! ([`super::priority`]), as a delta against the subset it acknowledged.
//!
//! Clients are independent of each other here, so their choices and
//! encodings run on the server's threads (rayon), each client's exactly as
//! it would alone; what they produce is queued in session order afterwards,
//! so every client is sent the same bytes whatever the thread count.

use bytes::Bytes;
use rayon::prelude::*;

use quiver_protocol::datagram::{EncodedSnapshot, Stamp};
use quiver_protocol::snapshot::bits::{BitStore, BitWriter};
use quiver_protocol::snapshot::plan::{Plan, Planned};
use quiver_protocol::snapshot::quantize;

use super::interest::InterestGrid;
use super::outbox::Outbox;
use super::priority::{Baseline, ClientView, Focus, Scratch};
use super::session::{ClientId, Session};
use super::snapshot::{EntityId, Frame, Sent, SnapshotLayout, SnapshotRing, Tally};
use super::states::{self, StateBits};

/// Bits of a snapshot datagram besides its entities (bincode header, the
/// part's bounds and section headers), kept out of the entities' budget.
const OVERHEAD_BITS: f64 = 320.0;

/// Clients handed to one thread at a time: enough that a task is worth its
/// scheduling, few enough that two threads share a thousand clients evenly.
const CLIENTS_PER_TASK: usize = 16;

/// What the snapshot path needs besides the sessions.
#[derive(Clone, Copy, Debug)]
pub struct Selection<'a> {
    pub frame: &'a Frame,
    /// The capture the shared deltas are written against: the one these
    /// clients were sent last, on a fast link their baseline.
    pub previous: Option<&'a Frame>,
    pub ring: &'a SnapshotRing,
    pub layout: &'a SnapshotLayout,
    /// Bits each client may be sent per snapshot (`None`: no limit).
    pub allowance: Option<f64>,
    /// Metres (0: every entity is looked at by every client).
    pub interest_radius: f64,
}

/// One client's datagrams of this snapshot.
#[derive(Debug, Default)]
struct Output {
    client: ClientId,
    datagrams: Vec<Bytes>,
    unencodable: bool,
    tally: Tally,
}

/// Working memory of one thread.
#[derive(Debug, Default)]
struct Work {
    scratch: Scratch,
    chosen: Vec<EntityId>,
    /// The chosen entities planned, in the same order: `bodies` bodies,
    /// then the particles.
    planned: Vec<Planned>,
    bodies: usize,
    bits: BitWriter,
    store: BitStore,
    /// The datagram being written.
    datagram: Vec<u8>,
}

/// Queues each playing client its own choice of `selection.frame`: what
/// fits the client's budget this period, and always its own avatar (so its
/// clock, acks and prediction never wait). A snapshot that came out larger
/// than estimated leaves a debt that the next ones repay by carrying less.
pub fn send(selection: Selection<'_>, playing: Vec<&mut Session>, outbox: &mut Outbox) -> Sent {
    let frame = selection.frame;
    let grid = (selection.interest_radius > 0.0)
        .then(|| InterestGrid::new(frame, selection.interest_radius));
    let states = StateBits::new(frame, selection.previous);
    let mut playing = playing;
    let outputs: Vec<Output> = playing
        .par_iter_mut()
        .with_min_len(CLIENTS_PER_TASK)
        .map_init(Work::default, |work, session| {
            send_one(selection, grid.as_ref(), &states, session, work)
        })
        .collect();
    let mut sent = Sent::default();
    for output in outputs {
        sent.unencodable += u64::from(output.unencodable);
        sent.tally += output.tally;
        sent.datagrams += output.datagrams.len() as u64;
        for bytes in output.datagrams {
            outbox.datagram(output.client, bytes);
        }
    }
    sent
}

fn send_one(
    selection: Selection<'_>,
    grid: Option<&InterestGrid>,
    states: &StateBits,
    session: &mut Session,
    work: &mut Work,
) -> Output {
    let frame = selection.frame;
    let mut output = Output {
        client: session.id,
        ..Output::default()
    };
    let budget = selection.allowance.map(|bits| {
        session.budget_bits = (session.budget_bits + bits).min(bits);
        (session.budget_bits - OVERHEAD_BITS).max(0.0)
    });
    session.view.acknowledge(session.ack_snapshot_tick);
    let avatar = session
        .avatar
        .and_then(|id| selection.layout.entity_of_particle(id.0))
        .and_then(|e| frame.position(e).map(|p| (e, quantize::position_from(p))));
    let focus = Focus { avatar };
    output.tally = session.view.select(
        frame,
        grid,
        &focus,
        states,
        budget,
        &mut work.scratch,
        &mut work.chosen,
    );
    let baseline = session
        .view
        .baseline()
        .and_then(|b| selection.ring.by_seq(b.seq).map(|f| (b, &**f)));
    let shared = plan(frame, baseline, states, &session.view, work);
    let same_keys = baseline.map_or([false; 2], |(b, _)| same_keys(frame, &work.chosen, b));
    let (bodies, particles) = work.planned.split_at(work.bodies);
    let plan = Plan {
        bodies,
        particles,
        has_baseline: baseline.is_some(),
        same_keys,
        bounds: states.bounds,
        store: if shared { &states.store } else { &work.store },
    };
    let stamp = Stamp {
        tick: frame.tick,
        time: frame.time,
        baseline: baseline.map_or(0, |(b, _)| b.tick),
        ack_input: session.last_applied,
    };
    let datagrams = &mut output.datagrams;
    let Ok(total_len) = EncodedSnapshot::write_planned(
        stamp,
        &plan,
        session.max_datagram,
        &mut work.datagram,
        |bytes| datagrams.push(Bytes::copy_from_slice(bytes)),
    ) else {
        output.datagrams.clear();
        output.unencodable = true;
        return output;
    };
    if selection.allowance.is_some() {
        session.budget_bits -= (total_len * 8) as f64;
    }
    session
        .view
        .record_sent(frame.seq, frame.tick, &work.chosen);
    session.snapshot_datagrams += output.datagrams.len() as u64;
    output
}

/// Plans each chosen entity into `work.planned` (bodies first, then
/// particles, as the chosen are in entity order): a delta when the
/// baseline has it (the snapshot before's bits when that is the
/// baseline), else in full. Returns whether the plan's bits are
/// `states.store`'s own: when every entity's bits were written there
/// already (a client whose baseline is the snapshot before, or that has
/// none: on a fast link, nearly all), the plan points at them instead of
/// copying them; otherwise they are copied into `work.store`, beside the
/// deltas written for this client alone.
fn plan(
    frame: &Frame,
    baseline: Option<(Baseline<'_>, &Frame)>,
    states: &StateBits,
    view: &ClientView,
    work: &mut Work,
) -> bool {
    if baseline.is_none_or(|(b, _)| b.seq == states.previous)
        && plan_shared(frame, baseline.map(|(b, _)| b.seq), states, view, work)
    {
        return true;
    }
    work.bits.clear();
    let mut bits = std::mem::take(&mut work.bits);
    plan_copied(frame, baseline, states, view, work, &mut bits);
    bits.finish_into(&mut work.store);
    work.bits = bits;
    false
}

/// [`plan`] as ranges of `states.store`, against the snapshot numbered
/// `baseline` (`states.previous`, or none); false at an entity whose bits
/// are not there.
fn plan_shared(
    frame: &Frame,
    baseline: Option<u32>,
    states: &StateBits,
    view: &ClientView,
    work: &mut Work,
) -> bool {
    work.planned.clear();
    work.bodies = 0;
    for &e in &work.chosen {
        let Some(key) = states.key(e) else { continue };
        let in_baseline = baseline.is_some() && view.in_baseline(e);
        let changed = !in_baseline || baseline.is_some_and(|seq| frame.changed(e) > seq);
        let range = if !changed {
            states::Range::default()
        } else if in_baseline {
            match states.delta(e) {
                Some(r) => r,
                None => return false,
            }
        } else {
            states.full(e)
        };
        work.bodies += usize::from(frame.is_body(e));
        work.planned.push(Planned {
            key,
            in_baseline,
            changed,
            start: range.start,
            bits: range.bits,
        });
    }
    true
}

/// [`plan`] into `bits`: each entity's bits copied there from
/// `states.store`, or written against its baseline's state.
fn plan_copied(
    frame: &Frame,
    baseline: Option<(Baseline<'_>, &Frame)>,
    states: &StateBits,
    view: &ClientView,
    work: &mut Work,
    w: &mut BitWriter,
) {
    work.planned.clear();
    work.bodies = 0;
    for &e in &work.chosen {
        let (Some(now), Some(key)) = (frame.get(e), states.key(e)) else {
            continue;
        };
        let base = baseline.filter(|_| view.in_baseline(e));
        let changed = base.is_none_or(|(b, _)| frame.changed(e) > b.seq);
        let stored = match base {
            _ if !changed => Some(states::Range::default()),
            None => Some(states.full(e)),
            Some((b, _)) if b.seq == states.previous => states.delta(e),
            Some(_) => None,
        };
        let start = w.bit_len();
        match (stored, base) {
            (Some(r), _) => w.append_range(&states.store, r.start as usize, r.bits as usize),
            (None, Some((_, base_frame))) => {
                states::write(now, base_frame.get(e), &states.bounds, w)
            }
            (None, None) => {}
        }
        work.bodies += usize::from(frame.is_body(e));
        work.planned.push(Planned {
            key,
            in_baseline: base.is_some(),
            changed,
            start: start as u32,
            bits: (w.bit_len() - start) as u32,
        });
    }
}

/// Per kind: whether the chosen entities are exactly the baseline's.
fn same_keys(frame: &Frame, chosen: &[EntityId], baseline: Baseline<'_>) -> [bool; 2] {
    fn split<'l>(frame: &Frame, list: &'l [EntityId]) -> (&'l [EntityId], &'l [EntityId]) {
        list.split_at(list.partition_point(|&e| frame.is_body(e)))
    }
    let (now_b, now_p) = split(frame, chosen);
    let (then_b, then_p) = split(frame, baseline.entities);
    [now_b == then_b, now_p == then_p]
}
