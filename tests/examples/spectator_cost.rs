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
use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::control::ClientControl;
use quiver_protocol::datagram::{self, ClientDatagram, Input};
use quiver_server::core::{ServerCore, Transmit};
use quiver_server::net::spectators::{Feed, Publisher};
use quiver_tests::harness::{MAX_DATAGRAM, playground_server};

const PLAYERS: usize = 1000;
const SPECTATORS: usize = 8;
const TICK: Duration = Duration::from_micros(16_667);

/// A server with `PLAYERS` joined and one input datagram for each.
fn server() -> anyhow::Result<(ServerCore, Vec<(u32, Vec<u8>)>)> {
    let mut server = playground_server(PLAYERS);
    let mut inputs = Vec::with_capacity(PLAYERS);
    for i in 0..PLAYERS {
        let client = server.connect(Duration::ZERO, MAX_DATAGRAM);
        server.handle_control(
            Duration::ZERO,
            client,
            ClientControl::Hello {
                version: PROTOCOL_VERSION,
                name: format!("bot{i}"),
                token: None,
            },
        );
        let angle = i as f32 * 0.618;
        let input = Input {
            sequence: 1,
            tick: 1,
            movement: [angle.cos(), 0.0, angle.sin()],
            jump: false,
            grab: false,
        };
        inputs.push((
            client,
            datagram::encode_client(&ClientDatagram::Input {
                inputs: vec![input],
                ack_snapshot_tick: 0,
            })?,
        ));
    }
    anyhow::ensure!(server.players() == PLAYERS, "not every player joined");
    while server.poll_transmit().is_some() {}
    Ok((server, inputs))
}

/// One tick: inputs in, a step, everything out (told to the publisher, as
/// the driver tells it), then the publisher and the readers. Returns its time.
fn tick(
    server: &mut ServerCore,
    inputs: &[(u32, Vec<u8>)],
    now: Duration,
    feed: Option<(&mut Publisher, &mut [Reader])>,
) -> Duration {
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
    if let Some((publisher, readers)) = feed {
        publisher.after_tick(server);
        for reader in readers.iter_mut() {
            bytes += reader.take();
        }
    }
    std::hint::black_box(bytes);
    start.elapsed()
}

/// One spectator's side of the feed, as `/live` reads it.
struct Reader {
    frames: tokio::sync::watch::Receiver<
        Option<std::sync::Arc<quiver_server::net::spectators::LiveFrame>>,
    >,
    stats: tokio::sync::watch::Receiver<
        Option<std::sync::Arc<quiver_server::net::spectators::LiveStats>>,
    >,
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
    let mut alone = Vec::with_capacity(rounds);
    let mut with = Vec::with_capacity(rounds);
    for round in 0..rounds {
        now += TICK;
        // Which goes first alternates, so neither always finds caches warm.
        let (a, b) = if round % 2 == 0 {
            let a = tick(&mut plain, &plain_inputs, now, None);
            let b = tick(
                &mut watched,
                &watched_inputs,
                now,
                Some((&mut publisher, &mut readers)),
            );
            (a, b)
        } else {
            let b = tick(
                &mut watched,
                &watched_inputs,
                now,
                Some((&mut publisher, &mut readers)),
            );
            let a = tick(&mut plain, &plain_inputs, now, None);
            (a, b)
        };
        alone.push(a.as_secs_f64() * 1e3);
        with.push(b.as_secs_f64() * 1e3);
    }
    anyhow::ensure!(
        plain.players() == PLAYERS && watched.players() == PLAYERS,
        "players were dropped"
    );
    let taken: u64 = readers.iter().map(|r| r.frames_taken).sum();
    let (a, b) = (median(&mut alone), median(&mut with));
    println!(
        "{PLAYERS} players, {rounds} ticks each, interleaved: median tick {a:.3} ms alone, \
         {b:.3} ms with {SPECTATORS} spectators ({:+.1} %); frames taken by the spectators: {taken}",
        (b / a - 1.0) * 100.0,
    );
    Ok(())
}
