//! Hostile traffic for load-under-attack runs (loopback or the operator's own
//! test hosts only): raw UDP garbage at the server's port, garbage datagrams
//! inside a real QUIC connection, and connection attempts with bad tokens.
//! Everything is bounded in count; the honest bots of the same run measure
//! what it cost them.

use std::net::SocketAddr;
use std::time::Duration;

use quiver_physics::rng::SplitMix64;

use crate::core::{ClientEvent, ClientOptions};
use crate::net::{CertPin, ConnectOptions, Connection, NetError, connection::client_endpoint};

/// What to send.
#[derive(Clone, Debug)]
pub struct AttackConfig {
    pub server: SocketAddr,
    pub pin: CertPin,
    /// Random UDP datagrams straight at the server's socket.
    pub udp_garbage: usize,
    /// Random datagrams inside one established QUIC connection.
    pub quic_garbage: usize,
    /// Connections that say `Hello` with `bad_token`.
    pub bad_token_attempts: usize,
    pub bad_token: String,
    pub seed: u64,
}

/// What happened to it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttackOutcome {
    pub udp_sent: usize,
    pub quic_garbage_sent: usize,
    pub bad_token_attempts: usize,
    /// Attempts the server refused with a reason (kicked or closed).
    pub bad_token_refused: usize,
    /// Attempts the server let play (with a bad token: a failure).
    pub bad_token_admitted: usize,
    /// A few of the reasons given.
    pub reasons: Vec<String>,
}

fn garbage(rng: &mut SplitMix64, max: usize) -> Vec<u8> {
    let len = 1 + (rng.next_u64() as usize) % max.max(1);
    (0..len).map(|_| rng.next_u64() as u8).collect()
}

/// Sends the configured attack and waits (bounded) for the server's answers.
pub async fn run(config: AttackConfig) -> Result<AttackOutcome, NetError> {
    if !config.server.ip().is_loopback() {
        // Tests and documented runs attack only this machine.
        return Err(NetError::Connect {
            addr: config.server,
            reason: "attack traffic goes to loopback only".into(),
        });
    }
    let mut rng = SplitMix64::new(config.seed);
    let mut outcome = AttackOutcome::default();
    let udp = tokio::net::UdpSocket::bind("127.0.0.1:0")
        .await
        .map_err(NetError::Socket)?;
    for _ in 0..config.udp_garbage {
        if udp
            .send_to(&garbage(&mut rng, 1400), config.server)
            .await
            .is_ok()
        {
            outcome.udp_sent += 1;
        }
    }
    if config.quic_garbage > 0 {
        let options = ConnectOptions::new(config.server, config.pin.clone(), "garbage");
        let connection = Connection::connect(options).await?;
        for _ in 0..config.quic_garbage {
            let bytes = bytes::Bytes::from(garbage(&mut rng, 1000));
            if connection.quic().send_datagram(bytes).is_ok() {
                outcome.quic_garbage_sent += 1;
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        drop(connection);
    }
    let endpoint = client_endpoint(config.server)?;
    let mut attempts = Vec::new();
    for i in 0..config.bad_token_attempts {
        let mut options =
            ConnectOptions::new(config.server, config.pin.clone(), &format!("forger{i}"));
        options.token = Some(config.bad_token.clone());
        let endpoint = endpoint.clone();
        attempts.push(tokio::spawn(async move {
            let mut connection =
                Connection::connect_on(endpoint, options, ClientOptions::default()).await?;
            let answer = tokio::time::timeout(Duration::from_secs(5), async {
                loop {
                    match connection.next_event().await {
                        Some(ClientEvent::Welcome { .. }) => return Err("admitted".to_string()),
                        Some(ClientEvent::Closed { reason }) => return Ok(reason),
                        Some(_) => {}
                        None => return Ok("connection ended".to_string()),
                    }
                }
            })
            .await
            .unwrap_or_else(|_| Ok("no answer in 5 s".to_string()));
            Ok::<_, NetError>(answer)
        }));
    }
    for attempt in attempts {
        outcome.bad_token_attempts += 1;
        match attempt.await {
            Ok(Ok(Ok(reason))) => {
                outcome.bad_token_refused += 1;
                if outcome.reasons.len() < 3 && !outcome.reasons.contains(&reason) {
                    outcome.reasons.push(reason);
                }
            }
            Ok(Ok(Err(_))) => outcome.bad_token_admitted += 1,
            Ok(Err(e)) => {
                // Refused during the handshake counts as refused too.
                outcome.bad_token_refused += 1;
                if outcome.reasons.len() < 3 {
                    outcome.reasons.push(e.to_string());
                }
            }
            Err(_) => {}
        }
    }
    endpoint.close(0u32.into(), b"attack done");
    Ok(outcome)
}
