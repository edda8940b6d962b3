//! Many bots in one process, one quinn endpoint per thread: what
//! `quiver-client bot` and `quiver-client load` run. Each bot is a full client (interpolation,
//! and prediction unless `--predict none`) in its own task, updating as
//! often as its inputs go (every tick, or once per snapshot); the
//! swarm ramps them up, shows live counts, and gathers each bot's metrics for
//! the [`report`].
//!
//! The ramp is paced by what the server admits as well as by its rate: a
//! swarm's bots all come from one address, and a server's admission gate
//! sets up only a few connections of one source at once (a flood's defence),
//! refusing the rest. At most [`SETTING_UP`] bots are between their first
//! Initial and their `Welcome` at a time; the others wait their turn, so
//! that none spends its connect deadline on refusals while an overloaded
//! machine finishes the handshakes before it.

pub mod attack;
pub mod report;
mod thresholds;

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use quiver_physics::rng::SplitMix64;
use quiver_protocol::token::{self, TokenClaims, TokenSecret};
use tokio::sync::Semaphore;

use crate::bot::{Behaviour, Brain};
use crate::core::{
    ClientCounters, ClientEvent, ClientMetrics, ClientOptions, ClientPhase, snapshot_spacing,
};
use crate::net::{CertPin, ConnectOptions, Connection, NetError, connection::client_endpoint};

pub use report::{BotOutcome, Report};
pub use thresholds::Thresholds;

/// Bots being set up at once: the server's default per-source limit
/// (`quiver-server`'s admission gate), which more only turn into refusals.
pub const SETTING_UP: usize = 8;

/// What to run.
#[derive(Clone, Debug)]
pub struct SwarmConfig {
    pub server: SocketAddr,
    pub pin: CertPin,
    pub bots: usize,
    /// Bots started per second (0: all at once).
    pub ramp_per_s: f64,
    /// How long each bot plays once connected.
    pub duration: Duration,
    pub behaviour: Behaviour,
    pub seed: u64,
    pub client: ClientOptions,
    /// One token for every bot (a server that checks tokens admits it once).
    pub token: Option<String>,
    /// Mint each bot its own token (client id `i + 1`, name `bot{i}`) with
    /// this secret, valid from this unix time: for load tests of servers run
    /// with `--auth-secret-file`.
    pub mint: Option<(TokenSecret, u64)>,
    pub names: Names,
    /// The first bot's index across all the processes of one load (`load
    /// --shard K/N` starts shard K at `(K - 1) * bots`): names, minted client
    /// ids and seeds follow the index, so shards never collide.
    pub first_index: usize,
}

/// What the bots are called (and the names their minted tokens carry).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Names {
    /// `PREFIX0`, `PREFIX1`, ...
    Prefix(String),
    /// Every bot this name (a connect token made for one player).
    Exact(String),
}

impl Default for Names {
    fn default() -> Self {
        Names::Prefix("bot".into())
    }
}

impl Names {
    /// Bot `index`'s name.
    pub fn of(&self, index: usize) -> String {
        match self {
            Names::Prefix(prefix) => format!("{prefix}{index}"),
            Names::Exact(name) => name.clone(),
        }
    }
}

/// Live counts for a progress display.
#[derive(Debug, Default)]
pub struct Live {
    pub attempted: AtomicU64,
    pub connected: AtomicU64,
    pub dropped: AtomicU64,
    pub finished: AtomicU64,
    pub snapshots: AtomicU64,
    /// The newest RTT sample of any bot (µs).
    pub rtt_us: AtomicU64,
}

/// Runs the swarm until every bot finished (its duration, or a failure), on
/// the caller's runtime and one endpoint.
pub async fn run(config: SwarmConfig, live: Arc<Live>) -> Result<Vec<BotOutcome>, NetError> {
    let setting_up = Arc::new(Semaphore::new(SETTING_UP));
    let lane = Lane {
        first: 0,
        stride: 1,
        started: Instant::now(),
    };
    let outcomes = run_lane(&config, &live, setting_up, lane).await?;
    Ok(outcomes.into_iter().map(|(_, outcome)| outcome).collect())
}

/// [`run`] on `threads` threads, each a current-thread runtime with its own
/// endpoint and every `threads`-th bot. PERF: a bot's tasks (its loop, its
/// connection's driver, the endpoint's) wake one another for every packet;
/// on one thread that is a queue push, across a work-stealing runtime's
/// threads it is often a futex wake-up and a context switch. The ramp, the
/// setting-up limit and the bots' order are those of [`run`].
pub async fn run_threads(
    config: SwarmConfig,
    live: Arc<Live>,
    threads: usize,
) -> Result<Vec<BotOutcome>, NetError> {
    let threads = threads.clamp(1, config.bots.max(1));
    let setting_up = Arc::new(Semaphore::new(SETTING_UP));
    let started = Instant::now();
    let mut lanes = Vec::with_capacity(threads);
    for first in 0..threads {
        let (done, result) = tokio::sync::oneshot::channel();
        let (config, live, setting_up) = (config.clone(), live.clone(), setting_up.clone());
        let lane = Lane {
            first,
            stride: threads,
            started,
        };
        std::thread::Builder::new()
            .name(format!("bots-{first}"))
            .spawn(move || {
                let outcomes = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .map_err(NetError::Socket)
                    .and_then(|runtime| {
                        runtime.block_on(run_lane(&config, &live, setting_up, lane))
                    });
                let _ = done.send(outcomes);
            })
            .map_err(NetError::Socket)?;
        lanes.push(result);
    }
    let mut outcomes = Vec::with_capacity(config.bots);
    for lane in lanes {
        match lane.await {
            Ok(lane) => outcomes.extend(lane?),
            Err(_) => {
                return Err(NetError::Quic(
                    "a bots thread ended without a result".into(),
                ));
            }
        }
    }
    outcomes.sort_by_key(|(k, _)| *k);
    Ok(outcomes.into_iter().map(|(_, outcome)| outcome).collect())
}

/// Which of a swarm's bots one runtime runs: `first`, `first + stride`, ...,
/// each started when the ramp from `started` reaches it.
#[derive(Clone, Copy, Debug)]
struct Lane {
    first: usize,
    stride: usize,
    started: Instant,
}

/// Runs a lane's bots on one endpoint until each finished; each outcome
/// with its bot's place in the swarm.
async fn run_lane(
    config: &SwarmConfig,
    live: &Arc<Live>,
    setting_up: Arc<Semaphore>,
    lane: Lane,
) -> Result<Vec<(usize, BotOutcome)>, NetError> {
    let endpoint = client_endpoint(config.server)?;
    let mut tasks = Vec::new();
    for k in (lane.first..config.bots).step_by(lane.stride) {
        let i = config.first_index + k;
        if config.ramp_per_s > 0.0 {
            let due = lane.started + Duration::from_secs_f64(k as f64 / config.ramp_per_s);
            tokio::time::sleep_until(due.into()).await;
        }
        let name = config.names.of(i);
        let mut options = ConnectOptions::new(config.server, config.pin.clone(), &name);
        // One probe for a closed port says it for the whole swarm.
        options.probe_closed_port = k == 0;
        options.token = match &config.mint {
            Some((secret, now)) => Some(mint_token(secret, *now, i, &name, config.seed)?),
            None => config.token.clone(),
        };
        let brain = Brain::new(
            config.behaviour,
            config.seed.wrapping_mul(0x9E37).wrapping_add(i as u64),
        );
        let task = tokio::spawn(run_bot(
            endpoint.clone(),
            setting_up.clone(),
            options,
            config.client,
            brain,
            config.duration,
            live.clone(),
        ));
        tasks.push((k, task));
    }
    let mut outcomes = Vec::with_capacity(tasks.len());
    for (k, task) in tasks {
        let outcome = match task.await {
            Ok(outcome) => outcome,
            Err(e) => BotOutcome::failed(
                config.names.of(config.first_index + k),
                format!("bot task failed: {e}"),
            ),
        };
        outcomes.push((k, outcome));
    }
    endpoint.close(0u32.into(), b"swarm done");
    // Let the endpoint's driver send the closes before a lane's runtime goes.
    let _ = tokio::time::timeout(Duration::from_secs(1), endpoint.wait_idle()).await;
    Ok(outcomes)
}

/// Bot `index`'s token: client id `index + 1`, its name, ten minutes.
fn mint_token(
    secret: &TokenSecret,
    now: u64,
    index: usize,
    name: &str,
    seed: u64,
) -> Result<String, NetError> {
    let mut rng = SplitMix64::new(seed ^ now ^ (index as u64).wrapping_mul(0x9E37_79B9));
    let mut nonce = [0u8; 16];
    for chunk in nonce.chunks_mut(8) {
        chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    let claims = TokenClaims {
        client_id: index as u64 + 1,
        name: name.to_string(),
        expires: now + 600,
        nonce,
    };
    token::issue(&claims, secret).map_err(|e| NetError::Quic(format!("cannot mint a token: {e}")))
}

impl BotOutcome {
    fn failed(name: String, error: String) -> Self {
        Self {
            name,
            connected: false,
            dropped: None,
            connect_error: Some(error),
            played: Duration::ZERO,
            metrics: ClientMetrics::default(),
            counters: ClientCounters::default(),
            snapshot_spacing: 0.0,
            datagrams_shed: 0,
        }
    }
}

/// A bot's frames: as often as its core needs updating (the tick, or the
/// input datagram's interval); a late frame is skipped, never bunched.
fn frame_timer(core: &crate::core::ClientCore) -> tokio::time::Interval {
    let period = core
        .update_interval()
        .unwrap_or(Duration::from_secs_f64(1.0 / 60.0))
        .max(Duration::from_millis(1));
    let mut frame = tokio::time::interval(period);
    frame.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    frame
}

/// One bot: wait for a place among those `setting_up`, connect, wait for
/// `Welcome` (freeing the place), play for `duration`, leave.
async fn run_bot(
    endpoint: quinn::Endpoint,
    setting_up: Arc<Semaphore>,
    options: ConnectOptions,
    client: ClientOptions,
    mut brain: Brain,
    duration: Duration,
    live: Arc<Live>,
) -> BotOutcome {
    let name = options.name.clone();
    // The semaphore is never closed; were it, the bot would go unpaced.
    let mut place = setting_up.acquire_owned().await.ok();
    live.attempted.fetch_add(1, Ordering::Relaxed);
    let mut connection = match Connection::connect_on(endpoint, options, client).await {
        Ok(c) => c,
        Err(e) => {
            live.dropped.fetch_add(1, Ordering::Relaxed);
            live.finished.fetch_add(1, Ordering::Relaxed);
            tracing::debug!("{name}: {e}");
            return BotOutcome::failed(name, e.to_string());
        }
    };
    let mut welcomed_at: Option<Instant> = None;
    let mut dropped = None;
    let mut frame = tokio::time::interval(Duration::from_secs_f64(1.0 / 60.0));
    frame.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let join_deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if welcomed_at.is_some_and(|t| t.elapsed() >= duration) {
            break;
        }
        if welcomed_at.is_none() && Instant::now() >= join_deadline {
            dropped = Some("no Welcome within 10 s".to_string());
            break;
        }
        tokio::select! {
            event = connection.next_event() => match event {
                Some(ClientEvent::Welcome { client_id, avatar }) => {
                    tracing::debug!("{name}: joined as client {client_id}, avatar {avatar}");
                    welcomed_at = Some(Instant::now());
                    place = None;
                    live.connected.fetch_add(1, Ordering::Relaxed);
                    frame = frame_timer(connection.core());
                }
                Some(ClientEvent::Snapshot { complete: true, .. }) => {
                    live.snapshots.fetch_add(1, Ordering::Relaxed);
                }
                Some(ClientEvent::TickRate { tick_hz, .. }) => {
                    tracing::debug!("{name}: tick rate now {tick_hz} Hz");
                    frame = frame_timer(connection.core());
                }
                Some(ClientEvent::Closed { reason }) => {
                    tracing::debug!("{name}: closed: {reason}");
                    dropped = Some(reason);
                    break;
                }
                Some(_) => {}
                None => {
                    dropped = Some("connection ended".into());
                    break;
                }
            },
            _ = frame.tick() => {
                let now = connection.now();
                let controls = brain.controls(now, connection.core());
                connection.update(controls);
                if let Some(rtt) = connection.core().time_sync().map(|s| s.rtt()) {
                    live.rtt_us.store((rtt * 1e6) as u64, Ordering::Relaxed);
                }
            }
        }
    }
    drop(place);
    let connected = welcomed_at.is_some();
    if dropped.is_some() && connected {
        live.dropped.fetch_add(1, Ordering::Relaxed);
    }
    live.finished.fetch_add(1, Ordering::Relaxed);
    let core = connection.core();
    let spacing = core
        .welcome()
        .map(|w| snapshot_spacing(w.snapshot_hz, w.dt))
        .unwrap_or(0.0);
    let mut metrics = core.metrics().clone();
    if dropped.is_none()
        && let Some(end) = core.server_time(connection.now())
    {
        metrics.end_play(end);
    }
    let outcome = BotOutcome {
        name: name.clone(),
        connected,
        dropped: if connected { dropped.clone() } else { None },
        connect_error: if connected { None } else { dropped },
        played: welcomed_at.map_or(Duration::ZERO, |t| t.elapsed()),
        metrics,
        counters: core.counters(),
        snapshot_spacing: spacing,
        datagrams_shed: connection.datagrams_shed(),
    };
    tracing::debug!(
        "{name}: {} snapshots, {} corrections, phase {:?}",
        outcome.metrics.snapshots_received,
        outcome.metrics.corrections,
        core.phase()
    );
    if !matches!(core.phase(), ClientPhase::Closed(_)) {
        connection.leave().await;
    }
    outcome
}
