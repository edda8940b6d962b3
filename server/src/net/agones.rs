//! `--agones`: the server as an Agones GameServer, through the official SDK
//! (the `agones` crate: gRPC to the SDK server that Agones runs beside each
//! game server pod, on `localhost:$AGONES_SDK_GRPC_PORT`, 9357 by default).
//!
//! - [`Agones::connect`] at start, bounded in time: no SDK server is an
//!   error before the server says it listens, never a wait without end;
//! - [`Agones::ready`]: labels for the scene and the tick rate, the player
//!   capacity, then `Ready()`;
//! - [`Agones::spawn`]: a task of its own that sends `Health()` every second
//!   while the tick loop runs (it reads [`Telemetry`], so a stalled loop
//!   stops the pings and Agones marks the server unhealthy), tracks players
//!   on join and leave (the alpha player-tracking calls), and keeps the
//!   tick-rate label current. A failed call is logged and the next one tried;
//!   the tick loop never waits on Agones;
//! - [`AgonesTask::shutdown`]: `Shutdown()` when the match ends.

use std::collections::HashSet;
use std::time::Duration;

use tokio::sync::{broadcast, oneshot};
use tokio::task::JoinHandle;

use super::telemetry::Telemetry;
use crate::core::ServerEvent;

/// How often `Health()` is sent while the tick loop runs.
pub const HEALTH_EVERY: Duration = Duration::from_secs(1);

/// Label keys (Agones prefixes them with `agones.dev/sdk-`).
pub const SCENE_LABEL: &str = "quiver-scene";
pub const TICK_RATE_LABEL: &str = "quiver-tick-hz";

#[derive(Debug, thiserror::Error)]
pub enum AgonesError {
    #[error(
        "--agones: no Agones SDK server answered at localhost:{port} within {} s \
         (is the server running in an Agones pod? AGONES_SDK_GRPC_PORT sets the port)",
        timeout.as_secs_f64()
    )]
    Unreachable { port: u16, timeout: Duration },
    #[error("--agones: {call} failed: {source}")]
    Call {
        call: &'static str,
        #[source]
        source: agones::errors::Error,
    },
}

fn failed(call: &'static str) -> impl FnOnce(agones::errors::Error) -> AgonesError {
    move |source| AgonesError::Call { call, source }
}

/// A connection to the SDK server.
pub struct Agones {
    sdk: agones::Sdk,
    /// The cluster takes the alpha player-tracking calls.
    tracking: bool,
}

impl std::fmt::Debug for Agones {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agones").finish_non_exhaustive()
    }
}

/// The SDK server's port as the SDK reads it.
fn sdk_port() -> u16 {
    std::env::var("AGONES_SDK_GRPC_PORT")
        .ok()
        .and_then(|p| p.parse().ok())
        .unwrap_or(9357)
}

impl Agones {
    /// Connects to the SDK server, waiting at most `timeout` for it.
    pub async fn connect(timeout: Duration) -> Result<Self, AgonesError> {
        let port = sdk_port();
        let unreachable = AgonesError::Unreachable { port, timeout };
        match tokio::time::timeout(timeout, agones::Sdk::new(Some(port), None)).await {
            Ok(Ok(sdk)) => Ok(Self {
                sdk,
                tracking: true,
            }),
            Ok(Err(_)) | Err(_) => Err(unreachable),
        }
    }

    /// Labels the game server with `scene` and `tick_hz`, sets its player
    /// capacity, and marks it `Ready`.
    pub async fn ready(
        &mut self,
        scene: &str,
        tick_hz: u32,
        capacity: usize,
    ) -> Result<(), AgonesError> {
        let sdk = &mut self.sdk;
        sdk.set_label(SCENE_LABEL, label_value(scene))
            .await
            .map_err(failed("SetLabel"))?;
        sdk.set_label(TICK_RATE_LABEL, tick_hz.to_string())
            .await
            .map_err(failed("SetLabel"))?;
        let mut alpha = sdk.alpha().clone();
        if let Err(e) = alpha.set_player_capacity(capacity as i64).await {
            // Player tracking is an alpha feature a cluster may leave off.
            tracing::warn!("Agones player tracking off (SetPlayerCapacity: {e})");
            self.tracking = false;
        }
        sdk.ready().await.map_err(failed("Ready"))
    }

    /// Health, player tracking and labels from now on, on a task of its own.
    pub fn spawn(self, telemetry: Telemetry) -> AgonesTask {
        let (stop, stopped) = oneshot::channel();
        let events = telemetry.events();
        let tracking = self.tracking;
        let task = tokio::spawn(follow(self.sdk, tracking, telemetry, events, stopped));
        AgonesTask { stop, task }
    }
}

/// The running Agones task.
pub struct AgonesTask {
    stop: oneshot::Sender<()>,
    task: JoinHandle<agones::Sdk>,
}

impl std::fmt::Debug for AgonesTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AgonesTask").finish_non_exhaustive()
    }
}

impl AgonesTask {
    /// Stops the pings and tells Agones the game server is done.
    pub async fn shutdown(self) -> Result<(), AgonesError> {
        let _ = self.stop.send(());
        let Ok(mut sdk) = self.task.await else {
            return Ok(());
        };
        let call = sdk.shutdown();
        match tokio::time::timeout(Duration::from_secs(5), call).await {
            Ok(result) => result.map_err(failed("Shutdown")),
            Err(elapsed) => Err(failed("Shutdown")(elapsed.into())),
        }
    }
}

/// Pings, players and labels until `stopped`; hands the SDK back.
async fn follow(
    mut sdk: agones::Sdk,
    tracking: bool,
    telemetry: Telemetry,
    mut events: broadcast::Receiver<ServerEvent>,
    mut stopped: oneshot::Receiver<()>,
) -> agones::Sdk {
    let mut health = sdk.health_check();
    let mut alpha = sdk.alpha().clone();
    let mut players: HashSet<u32> = HashSet::new();
    let mut every = tokio::time::interval(HEALTH_EVERY);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = &mut stopped => return sdk,
            _ = every.tick() => {
                if !telemetry.latest().alive(std::time::Instant::now()) {
                    tracing::warn!("tick loop stalled: no Agones health ping");
                    continue;
                }
                if health.send(()).await.is_err() {
                    tracing::warn!("Agones health stream closed: reopening it");
                    health = sdk.health_check();
                }
            }
            event = events.recv() => match event {
                Ok(ServerEvent::TickRate { to_hz, .. }) => {
                    if let Err(e) = sdk.set_label(TICK_RATE_LABEL, to_hz.to_string()).await {
                        tracing::warn!("Agones SetLabel failed (going on): {e}");
                    }
                }
                Ok(event) if tracking => track(&mut alpha, &mut players, &event).await,
                Ok(_) => {}
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    tracing::warn!(missed, "Agones player tracking missed events");
                }
                Err(broadcast::error::RecvError::Closed) => return sdk,
            },
        }
    }
}

/// The player-tracking call a join or leave asks for; a failure is logged,
/// not retried (the next event's call goes on).
async fn track(alpha: &mut agones::alpha::Alpha, players: &mut HashSet<u32>, event: &ServerEvent) {
    let result = match event {
        ServerEvent::Joined { client, .. } => {
            players.insert(*client);
            alpha.player_connect(client.to_string()).await.map(drop)
        }
        ServerEvent::Left { client, .. } | ServerEvent::Kicked { client, .. }
            if players.remove(client) =>
        {
            alpha.player_disconnect(client.to_string()).await.map(drop)
        }
        _ => Ok(()),
    };
    if let Err(e) = result {
        tracing::warn!("Agones player tracking call failed (going on): {e}");
    }
}

/// `text` as a Kubernetes label value: at most 63 of `[A-Za-z0-9._-]`,
/// starting and ending with a letter or digit (a scene file's stem).
pub fn label_value(text: &str) -> String {
    let stem = std::path::Path::new(text)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(text);
    let cleaned: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '-'
            }
        })
        .take(63)
        .collect();
    cleaned
        .trim_matches(|c: char| !c.is_ascii_alphanumeric())
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_valid_kubernetes_values() {
        assert_eq!(label_value("playground"), "playground");
        assert_eq!(label_value("scenes/box-stack.toml"), "box-stack");
        assert_eq!(label_value("/tmp/my scene!.toml"), "my-scene");
        assert_eq!(label_value(&"x".repeat(100)).len(), 63);
    }
}
