//! What 8 spectators cost a 1,000-player `playground` tick: two identical
//! servers (1,000 in-memory players each, every one sending an input each
//! tick, 30 snapshots/s at 60 Hz) stepped in turn, one of them publishing
//! to a spectator feed that 8 readers take every frame and every stats
//! message from, as `/live` does. The readers' work (the frame encoded once,
//! the stats turned into JSON for each) is counted with the tick, as if it
//! ran on the tick's own core. Interleaving the two servers round by round
//! puts both under the same load from the rest of the machine; the medians
//! of the two ticks per round and their ratio are printed.
//!
//! ```sh
//! cargo run --profile test -p quiver-tests --example spectator_cost -- 300
//! ```

use std::time::{Duration, Instant};

use quiver_physics::stats::median;
use quiver_server::core::{ServerCore, Transmit};
use quiver_server::net::spectators::{Feed, LiveFrame, LiveStats, Publisher};
use quiver_tests::harness::{join_players, playground_server};
use std::sync::Arc;
use tokio::sync::watch;

const PLAYERS: usize = 1000;
const SPECTATORS: usize = 8;
const TICK: Duration = Duration::from_micros(16_667);

/// Each player's id and the input datagram it sends every tick.
type Inputs = Vec<(u32, Vec<u8>)>;

/// A server with `PLAYERS` joined and one input datagram for each.
fn server() -> anyhow::Result<(ServerCore, Inputs)> {
    let mut server = playground_server(PLAYERS);
    let inputs = join_players(&mut server, PLAYERS);
    anyhow::ensure!(server.players() == PLAYERS, "not every player joined");
    Ok((server, inputs))
}

/// One tick: inputs in, a step, everything out (told to the publisher, as
/// the driver tells it), then the publisher and the readers. Returns its
/// whole time and the part the feed took (the publisher and the readers).
fn tick(
    server: &mut ServerCore,
    inputs: &[(u32, Vec<u8>)],
    now: Duration,
    feed: Option<(&mut Publisher, &mut [Reader])>,
) -> (Duration, Duration) {
    let start = Instant::now();
    for (client, input) in inputs {
        server.handle_datagram(now, *client, input);
    }
    server.step_once();
    let mut bytes = 0usize;
    let mut feed = feed;
    while let Some(t) = server.poll_transmit() {
        if let Transmit::Datagram { client, bytes: b } = &t {
            bytes += b.len();
            if let Some((publisher, _)) = feed.as_mut() {
                publisher.sent(*client, b.len());
            }
        }
    }
    let mut feeding = Duration::ZERO;
    if let Some((publisher, readers)) = feed {
        let began = Instant::now();
        publisher.after_tick(server);
        for reader in readers.iter_mut() {
            bytes += reader.take();
        }
        feeding = began.elapsed();
    }
    std::hint::black_box(bytes);
    (start.elapsed(), feeding)
}

/// One spectator's side of the feed, as `/live` reads it.
struct Reader {
    frames: watch::Receiver<Option<Arc<LiveFrame>>>,
    stats: watch::Receiver<Option<Arc<LiveStats>>>,
    frames_taken: u64,
}

impl Reader {
    /// Takes what is new; returns the bytes it would send.
    fn take(&mut self) -> usize {
        let mut bytes = 0;
        if self.frames.has_changed().unwrap_or(false)
            && let Some(frame) = self.frames.borrow_and_update().clone()
        {
            bytes += frame.bytes().len();
            self.frames_taken += 1;
        }
        if self.stats.has_changed().unwrap_or(false)
            && let Some(stats) = self.stats.borrow_and_update().clone()
        {
            bytes += stats.to_json(None).len();
        }
        bytes
    }
}

fn main() -> anyhow::Result<()> {
    let rounds: usize = match std::env::args().nth(1) {
        Some(n) => n.parse()?,
        None => 300,
    };
    let (mut plain, plain_inputs) = server()?;
    let (mut watched, watched_inputs) = server()?;
    let feed = Feed::new(&watched, "playground", SPECTATORS);
    let mut publisher = Publisher::new(feed.clone(), &watched);
    let mut readers: Vec<Reader> = (0..SPECTATORS)
        .map(|_| Reader {
            frames: feed.frames(),
            stats: feed.stats(),
            frames_taken: 0,
        })
        .collect();
    let permits: Vec<_> = (0..SPECTATORS).filter_map(|_| feed.admit()).collect();
    anyhow::ensure!(
        permits.len() == SPECTATORS,
        "the feed took fewer spectators"
    );

    // Warm up: the players spread out from their spawn points.
    let mut now = Duration::ZERO;
    for _ in 0..120 {
        now += TICK;
        tick(&mut plain, &plain_inputs, now, None);
        tick(
            &mut watched,
            &watched_inputs,
            now,
            Some((&mut publisher, &mut readers)),
        );
    }
    // A round is two ticks of each server (one of them snapshots: 30 Hz at
    // 60 Hz), so every round holds the same work.
    let mut alone = Vec::with_capacity(rounds);
    let mut with = Vec::with_capacity(rounds);
    let mut ratios = Vec::with_capacity(rounds);
    let mut share = Vec::with_capacity(rounds);
    let (mut fed_total, mut watched_total) = (Duration::ZERO, Duration::ZERO);
    for round in 0..rounds {
        let mut a = Duration::ZERO;
        let mut b = Duration::ZERO;
        let mut fed = Duration::ZERO;
        // Which goes first alternates, so neither always finds caches warm.
        let order = if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for watched_turn in order {
            for _ in 0..2 {
                let at = now + TICK;
                if watched_turn {
                    let (t, f) = tick(
                        &mut watched,
                        &watched_inputs,
                        at,
                        Some((&mut publisher, &mut readers)),
                    );
                    b += t;
                    fed += f;
                } else {
                    a += tick(&mut plain, &plain_inputs, at, None).0;
                }
                now = at;
            }
            now -= 2 * TICK;
        }
        now += 2 * TICK;
        alone.push(a.as_secs_f64() * 1e3 / 2.0);
        with.push(b.as_secs_f64() * 1e3 / 2.0);
        ratios.push(b.as_secs_f64() / a.as_secs_f64());
        share.push(fed.as_secs_f64() / (b - fed).as_secs_f64());
        fed_total += fed;
        watched_total += b;
    }
    anyhow::ensure!(
        plain.players() == PLAYERS && watched.players() == PLAYERS,
        "players were dropped"
    );
    let taken: u64 = readers.iter().map(|r| r.frames_taken).sum();
    let (a, b) = (median(&mut alone), median(&mut with));
    let (ratio, share) = (median(&mut ratios), median(&mut share));
    println!(
        "{PLAYERS} players, {rounds} rounds of 2 ticks each, interleaved: median tick {a:.3} ms alone, \
         {b:.3} ms with {SPECTATORS} spectators; median ratio per round {:+.2} %; \
         the feed's own part of the watched tick {:.2} % (median), {:.2} % ({:.0} µs a tick) \
         over the run, the stats' JSON every {:?} included; frames taken: {taken}",
        (ratio - 1.0) * 100.0,
        share * 100.0,
        fed_total.as_secs_f64() / (watched_total - fed_total).as_secs_f64() * 100.0,
        fed_total.as_secs_f64() * 1e6 / (2 * rounds) as f64,
        quiver_server::net::spectators::STATS_EVERY,
    );
    Ok(())
}
