//! A lossy UDP relay on loopback for tests over real sockets: it sits between
//! one client and a server and drops, delays (with jitter, so it reorders) and
//! can black out datagrams in both directions. Seeded, bounded: it forwards
//! only between 127.0.0.1 addresses and stops when dropped.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::task::JoinHandle;

use crate::link::Rng;

/// What the relay does to each datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impairment {
    pub loss: f64,
    pub delay: Duration,
    /// Each datagram's delay varies uniformly by up to ± this (reordering).
    pub jitter: Duration,
}

/// Counters of what crossed.
#[derive(Debug, Default)]
pub struct RelayCounters {
    pub forwarded: AtomicU64,
    pub dropped: AtomicU64,
}

/// A running relay; forwarding stops when it is dropped.
#[derive(Debug)]
pub struct Relay {
    /// Where the client should connect.
    pub addr: SocketAddr,
    blackout: Arc<AtomicBool>,
    pub counters: Arc<RelayCounters>,
    tasks: Vec<JoinHandle<()>>,
}

impl Relay {
    /// Relays between a client and `server` (both must be loopback).
    pub async fn start(
        server: SocketAddr,
        impairment: Impairment,
        seed: u64,
    ) -> std::io::Result<Self> {
        if !server.ip().is_loopback() {
            return Err(std::io::Error::other("the relay forwards to loopback only"));
        }
        let front = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
        let back = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
        back.connect(server).await?;
        let addr = front.local_addr()?;
        let blackout = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(RelayCounters::default());
        let client: Arc<Mutex<Option<SocketAddr>>> = Arc::new(Mutex::new(None));
        let shared = Shared {
            impairment,
            blackout: blackout.clone(),
            counters: counters.clone(),
        };
        let up = tokio::spawn(pump_up(
            front.clone(),
            back.clone(),
            client.clone(),
            shared.clone(),
            Rng::new(seed),
        ));
        let down = tokio::spawn(pump_down(
            back,
            front,
            client,
            shared,
            Rng::new(seed ^ 0x5555),
        ));
        Ok(Self {
            addr,
            blackout,
            counters,
            tasks: vec![up, down],
        })
    }

    /// Drops everything in both directions while `on`.
    pub fn set_blackout(&self, on: bool) {
        self.blackout.store(on, Ordering::Relaxed);
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        for task in &self.tasks {
            task.abort();
        }
    }
}

#[derive(Clone, Debug)]
struct Shared {
    impairment: Impairment,
    blackout: Arc<AtomicBool>,
    counters: Arc<RelayCounters>,
}

impl Shared {
    /// The delay for this datagram, or `None` to drop it.
    fn fate(&self, rng: &mut Rng) -> Option<Duration> {
        if self.blackout.load(Ordering::Relaxed) || rng.unit() < self.impairment.loss {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        self.counters.forwarded.fetch_add(1, Ordering::Relaxed);
        let jitter = self.impairment.jitter.as_secs_f64();
        let delay = self.impairment.delay.as_secs_f64() + rng.range(-jitter, jitter);
        Some(Duration::from_secs_f64(delay.max(0.0)))
    }
}

async fn pump_up(
    front: Arc<UdpSocket>,
    back: Arc<UdpSocket>,
    client: Arc<Mutex<Option<SocketAddr>>>,
    shared: Shared,
    mut rng: Rng,
) {
    let mut buf = vec![0u8; 65_536];
    while let Ok((n, from)) = front.recv_from(&mut buf).await {
        // An empty datagram is the client's closed-port probe, sent from a
        // socket of its own: learning the client from it would send the
        // server's replies there, and the handshake would never finish.
        if n == 0 || !from.ip().is_loopback() {
            continue;
        }
        if let Ok(mut c) = client.lock() {
            c.get_or_insert(from);
        }
        let Some(delay) = shared.fate(&mut rng) else {
            continue;
        };
        let bytes = buf[..n].to_vec();
        let back = back.clone();
        tokio::spawn(async move {
            tokio::time::sleep(delay).await;
            let _ = back.send(&bytes).await;
        });
    }
}

async fn pump_down(
    back: Arc<UdpSocket>,
    front: Arc<UdpSocket>,
    client: Arc<Mutex<Option<SocketAddr>>>,
    shared: Shared,
    mut rng: Rng,
) {
    let mut buf = vec![0u8; 65_536];
    while let Ok(n) = back.recv(&mut buf).await {
        let to = client.lock().ok().and_then(|c| *c);
        let Some(to) = to else { continue };
        let Some(delay) = shared.fate(&mut rng) else {
            continue;
        };
        let bytes = buf[..n].to_vec();
        let front = front.clone();
        tokio::spawn(async move {
            tokio::time::sleep(delay).await;
            let _ = front.send_to(&bytes, to).await;
        });
    }
}
