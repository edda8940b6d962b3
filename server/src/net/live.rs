//! `/live`: one spectator's WebSocket. It is sent the scene's description
//! (text, once), then frames (binary) at the rate it asks for, at most the
//! snapshot rate, the overlay's `stats` (text, twice a second) and its own
//! `feed` counts (text, each second). It may send JSON text:
//! `{"rate": HZ}` and `{"follow": CLIENT}` (or `null`).
//!
//! Bad input ends the connection with a close frame that says why: binary
//! messages, text that is not such an object, a rate out of range, anything
//! over [`MAX_SPECTATOR_MESSAGE`] bytes.
//!
//! Frames are dropped, never queued, for a spectator that falls behind: each
//! frame is followed by a WebSocket ping carrying its number, and while more
//! than [`IN_FLIGHT`] frames are unanswered by a pong no frame is sent (the
//! feed's slot meanwhile holds only the newest, see [`super::spectators`]).
//! A ping is answered by the peer's WebSocket layer as it reads, so this
//! bounds what waits in socket buffers, which otherwise hold megabytes of
//! stale frames for a peer that reads slowly. A spectator that answers
//! nothing for [`STALL`] is closed.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::time::Duration;

use axum::Router;
use axum::extract::State;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade, close_code};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use tokio::sync::OwnedSemaphorePermit;
use tokio::time::Instant;

use super::spectators::Feed;
use crate::core::ClientId;

/// Largest message a spectator may send (bytes): requests are a few dozen.
pub const MAX_SPECTATOR_MESSAGE: usize = 4096;
/// A spectator whose socket takes nothing, or who answers no ping, for this
/// long is closed.
pub const STALL: Duration = Duration::from_secs(10);
/// Frames sent but not yet answered by a pong, at most.
pub const IN_FLIGHT: u32 = 4;
/// While frames are held back, the newest ping is repeated this often.
const REPING: Duration = Duration::from_millis(250);
/// How often a spectator is told its own counts.
const FEED_REPORT_EVERY: Duration = Duration::from_secs(1);

/// The viewer page, its assets, `/view.json` ("live") and `/live`.
pub fn routes(feed: Feed) -> Router {
    Router::new()
        .merge(quiver_view::assets::routes())
        .merge(quiver_view::assets::mode_route("live"))
        .route("/live", get(upgrade))
        .with_state(feed)
}

async fn upgrade(ws: WebSocketUpgrade, State(feed): State<Feed>) -> Response {
    let Some(permit) = feed.admit() else {
        let limit = feed.max_spectators();
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            format!("{limit} spectators already watch (--max-spectators {limit})\n"),
        )
            .into_response();
    };
    ws.max_message_size(MAX_SPECTATOR_MESSAGE)
        .max_frame_size(MAX_SPECTATOR_MESSAGE)
        .on_upgrade(move |socket| spectate(socket, feed, permit))
}

/// What a spectator asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Request {
    pub rate: Option<u32>,
    /// `Some(None)`: follow no one.
    pub follow: Option<Option<ClientId>>,
}

/// Parses a spectator's text message; the error says what was wrong.
pub fn parse_request(text: &str, max_rate: u32) -> Result<Request, String> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let serde_json::Value::Object(map) = value else {
        return Err("expected a JSON object like {\"rate\": 30}".into());
    };
    let mut request = Request::default();
    for (key, value) in map {
        match key.as_str() {
            "rate" => {
                let hz = value
                    .as_f64()
                    .filter(|hz| hz.is_finite())
                    .ok_or_else(|| format!("rate {value} is not a number"))?;
                if !(hz >= 1.0 && hz <= f64::from(max_rate)) {
                    return Err(format!(
                        "rate {hz} is not in 1..={max_rate} (the snapshot rate)"
                    ));
                }
                request.rate = Some(hz.round() as u32);
            }
            "follow" => {
                request.follow = Some(match value {
                    serde_json::Value::Null => None,
                    v => Some(
                        v.as_u64()
                            .and_then(|c| ClientId::try_from(c).ok())
                            .ok_or_else(|| format!("follow {v} is not a client id"))?,
                    ),
                });
            }
            other => return Err(format!("unknown key `{other}` (expected rate, follow)")),
        }
    }
    Ok(request)
}

/// What one spectator was sent and what it missed: frames superseded
/// before it got to them, and frames held back while it had
/// [`IN_FLIGHT`] unanswered.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Drops {
    pub sent: u64,
    pub dropped: u64,
    /// The newest frame looked at.
    seen: Option<u32>,
    /// Frames sent whose ping no pong has answered yet, oldest first.
    unanswered: VecDeque<u32>,
}

impl Drops {
    /// Frame `sequence` is the newest there is: those between it and the
    /// last one seen were superseded unseen.
    pub fn seen(&mut self, sequence: u32) {
        if let Some(seen) = self.seen {
            self.dropped += u64::from(sequence.saturating_sub(seen).saturating_sub(1));
        }
        self.seen = Some(sequence);
    }

    /// Whether the frame due now is held back (and so dropped) because
    /// [`IN_FLIGHT`] frames are unanswered.
    pub fn hold_back(&mut self) -> bool {
        let waiting = self.waiting();
        if waiting {
            self.dropped += 1;
        }
        waiting
    }

    /// Frame `sequence` went out, a ping after it.
    pub fn sent(&mut self, sequence: u32) {
        self.sent += 1;
        self.unanswered.push_back(sequence);
    }

    /// A pong answered the ping after frame `sequence` (and so every
    /// earlier one: the peer reads in order).
    pub fn answered(&mut self, sequence: u32) {
        while self.unanswered.front().is_some_and(|&s| s <= sequence) {
            self.unanswered.pop_front();
        }
    }

    /// The newest frame sent that no pong has answered.
    pub fn newest_unanswered(&self) -> Option<u32> {
        self.unanswered.back().copied()
    }

    /// Whether frames are being held back for want of pongs.
    pub fn waiting(&self) -> bool {
        self.unanswered.len() >= IN_FLIGHT as usize
    }
}

enum Outcome {
    Sent,
    Gone,
}

/// Sends `message`, or gives up after [`STALL`].
async fn send(socket: &mut WebSocket, message: Message, feed: &Feed) -> Outcome {
    match tokio::time::timeout(STALL, socket.send(message)).await {
        Ok(Ok(())) => Outcome::Sent,
        Ok(Err(_)) => Outcome::Gone,
        Err(_) => {
            feed.counters().stalled.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("spectator closed: took nothing for {} s", STALL.as_secs());
            Outcome::Gone
        }
    }
}

async fn close(socket: &mut WebSocket, code: u16, reason: String) {
    let frame = CloseFrame {
        code,
        reason: reason.into(),
    };
    let _ = tokio::time::timeout(
        Duration::from_secs(1),
        socket.send(Message::Close(Some(frame))),
    )
    .await;
}

async fn spectate(mut socket: WebSocket, feed: Feed, _permit: OwnedSemaphorePermit) {
    let id = feed.next_spectator_id();
    let mut frames = feed.frames();
    let mut stats = feed.stats();
    let snapshot_hz = feed.snapshot_hz().max(1);
    let mut rate = snapshot_hz;
    let mut follow: Option<ClientId> = None;
    let mut drops = Drops::default();
    let mut next_frame = Instant::now();
    // Since when frames have been held back for want of a pong.
    let mut waiting_since: Option<Instant> = None;
    let mut last_ping = Instant::now();
    let mut report = tokio::time::interval(FEED_REPORT_EVERY);
    report.reset();
    if let Outcome::Gone = send(&mut socket, Message::Text(feed.hello().into()), &feed).await {
        return;
    }
    loop {
        tokio::select! {
            incoming = socket.recv() => match incoming {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(Message::Text(text))) => match parse_request(&text, snapshot_hz) {
                    Ok(request) => {
                        if let Some(hz) = request.rate {
                            rate = hz;
                        }
                        if let Some(client) = request.follow {
                            follow = client;
                            feed.follow(id, client);
                        }
                    }
                    Err(reason) => {
                        feed.counters().bad_messages.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(spectator = id, "spectator closed: {reason}");
                        close(&mut socket, close_code::POLICY, reason).await;
                        break;
                    }
                },
                Some(Ok(Message::Pong(payload))) => {
                    if let Ok(sequence) = <[u8; 4]>::try_from(&payload[..]) {
                        drops.answered(u32::from_le_bytes(sequence));
                    }
                    if !drops.waiting() {
                        waiting_since = None;
                    }
                }
                Some(Ok(Message::Binary(_))) => {
                    feed.counters().bad_messages.fetch_add(1, Ordering::Relaxed);
                    let reason = "the feed takes JSON text messages only".to_string();
                    tracing::warn!(spectator = id, "spectator closed: {reason}");
                    close(&mut socket, close_code::UNSUPPORTED, reason).await;
                    break;
                }
                Some(Ok(_)) => {}
            },
            changed = frames.changed() => {
                if changed.is_err() {
                    break;
                }
                let frame = frames.borrow_and_update().clone();
                let now = Instant::now();
                let Some(frame) = frame else { continue };
                let counters = feed.counters();
                let before = drops.dropped;
                drops.seen(frame.sequence);
                if rate < snapshot_hz && now < next_frame {
                    counters.frames_dropped.fetch_add(drops.dropped - before, Ordering::Relaxed);
                    continue;
                }
                let held_back = drops.hold_back();
                counters.frames_dropped.fetch_add(drops.dropped - before, Ordering::Relaxed);
                if held_back {
                    let since = *waiting_since.get_or_insert(now);
                    // Ask again now and then: a peer reads (and so answers)
                    // only when something arrives.
                    if now.duration_since(last_ping) >= REPING {
                        last_ping = now;
                        let newest = drops.newest_unanswered().unwrap_or(frame.sequence);
                        let ping = Message::Ping(newest.to_le_bytes().to_vec().into());
                        if let Outcome::Gone = send(&mut socket, ping, &feed).await {
                            break;
                        }
                    }
                    if now.duration_since(since) >= STALL {
                        counters.stalled.fetch_add(1, Ordering::Relaxed);
                        let stall = STALL.as_secs();
                        tracing::warn!(spectator = id, "spectator closed: answered no ping for {stall} s");
                        break;
                    }
                    continue;
                }
                // Half a snapshot early still counts as due, so jitter in
                // the tick does not halve the rate asked for.
                let period = Duration::from_secs_f64(1.0 / f64::from(rate));
                let slack = Duration::from_secs_f64(0.5 / f64::from(snapshot_hz));
                next_frame = now + period.saturating_sub(slack);
                if let Outcome::Gone = send(&mut socket, Message::Binary(frame.bytes()), &feed).await {
                    break;
                }
                let ping = Message::Ping(frame.sequence.to_le_bytes().to_vec().into());
                if let Outcome::Gone = send(&mut socket, ping, &feed).await {
                    break;
                }
                last_ping = Instant::now();
                drops.sent(frame.sequence);
                counters.frames_sent.fetch_add(1, Ordering::Relaxed);
            },
            changed = stats.changed() => {
                if changed.is_err() {
                    break;
                }
                let json = stats.borrow_and_update().as_ref().map(|s| s.to_json(follow));
                if let Some(json) = json
                    && let Outcome::Gone = send(&mut socket, Message::Text(json.into()), &feed).await
                {
                    break;
                }
            },
            _ = report.tick() => {
                let json = format!(
                    "{{\"type\":\"feed\",\"rate\":{rate},\"sent\":{},\"dropped\":{}}}",
                    drops.sent, drops.dropped
                );
                if let Outcome::Gone = send(&mut socket, Message::Text(json.into()), &feed).await {
                    break;
                }
            }
        }
    }
    feed.follow(id, None);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_parse_and_bad_ones_say_what_is_wrong() {
        assert_eq!(
            parse_request(r#"{"rate": 10, "follow": 3}"#, 30),
            Ok(Request {
                rate: Some(10),
                follow: Some(Some(3))
            })
        );
        assert_eq!(
            parse_request(r#"{"follow": null}"#, 30),
            Ok(Request {
                rate: None,
                follow: Some(None)
            })
        );
        assert_eq!(
            parse_request(r#"{"rate": 31}"#, 30),
            Err("rate 31 is not in 1..=30 (the snapshot rate)".into())
        );
        assert_eq!(
            parse_request(r#"{"speed": 1}"#, 30),
            Err("unknown key `speed` (expected rate, follow)".into())
        );
        assert_eq!(
            parse_request(r#"{"follow": -1}"#, 30),
            Err("follow -1 is not a client id".into())
        );
        assert!(parse_request("\u{0}garbage", 30).is_err_and(|e| e.starts_with("not JSON")));
        assert!(
            parse_request("[1, 2]", 30).is_err_and(|e| e.starts_with("expected a JSON object"))
        );
    }

    #[test]
    fn frames_are_dropped_when_superseded_or_unanswered() {
        let mut drops = Drops::default();
        // Frames 3 to 6 go out.
        for sequence in [3, 4, 5, 6] {
            drops.seen(sequence);
            assert!(!drops.hold_back());
            drops.sent(sequence);
        }
        assert_eq!(drops.dropped, 0);
        // Four unanswered: 9 is held back, and 7 and 8 were never seen.
        assert!(drops.waiting());
        drops.seen(9);
        assert!(drops.hold_back());
        assert_eq!(drops.dropped, 3);
        // A pong for 3: three in flight, so 10 may go.
        drops.answered(3);
        assert!(!drops.waiting());
        assert!(!drops.waiting());
        drops.seen(10);
        assert!(!drops.hold_back());
        drops.sent(10);
        assert_eq!((drops.sent, drops.dropped), (5, 3));
        // A pong answers everything sent before it.
        drops.answered(10);
        drops.seen(11);
        assert!(!drops.hold_back());
        drops.sent(11);
        assert!(!drops.waiting());
        assert_eq!(drops.unanswered, [11]);
    }
}
