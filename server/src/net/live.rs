//! `/live`: one spectator's WebSocket. It is sent the scene's description
//! (text, once), then frames (binary) at the rate it asks for, at most the
//! snapshot rate, the overlay's `stats` (text, twice a second) and its own
//! `feed` counts (text, each second). It may send JSON text:
//! `{"rate": HZ}` and `{"follow": CLIENT}` (or `null`).
//!
//! Bad input ends the connection with a close frame that says why: binary
//! messages, text that is not such an object, a rate out of range, anything
//! over [`MAX_SPECTATOR_MESSAGE`] bytes. A spectator that stops reading is
//! sent the newest frame whenever its socket takes one (the rest are
//! dropped, see [`super::spectators`]) and is closed after [`STALL`] with
//! nothing taken.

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
/// A spectator whose socket takes nothing for this long is closed.
pub const STALL: Duration = Duration::from_secs(10);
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

/// Frames published while this spectator's socket was still taking an
/// earlier one: they are never sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Drops {
    pub sent: u64,
    pub dropped: u64,
}

impl Drops {
    /// Frame `sent` went out; `newest` was published meanwhile.
    pub fn after_send(&mut self, sent: u32, newest: u32) {
        self.sent += 1;
        self.dropped += u64::from(newest.saturating_sub(sent).saturating_sub(1));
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
                if rate < snapshot_hz && now < next_frame {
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
                let newest = frames.borrow().as_ref().map_or(frame.sequence, |f| f.sequence);
                let before = drops.dropped;
                drops.after_send(frame.sequence, newest);
                let counters = feed.counters();
                counters.frames_sent.fetch_add(1, Ordering::Relaxed);
                counters.frames_dropped.fetch_add(drops.dropped - before, Ordering::Relaxed);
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
    fn frames_superseded_during_a_send_count_as_dropped() {
        let mut drops = Drops::default();
        drops.after_send(1, 1);
        drops.after_send(2, 3);
        drops.after_send(3, 9);
        assert_eq!(
            drops,
            Drops {
                sent: 3,
                dropped: 5
            }
        );
    }
}
