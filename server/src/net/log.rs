//! One log line per [`ServerEvent`], each with the client id and name as
//! fields (so `--log-format json` gives a log shipper `client` and `name` to
//! index), the reason where there is one.

use crate::core::ServerEvent;

pub fn event(event: &ServerEvent) {
    match event {
        ServerEvent::Joined {
            client,
            name,
            admin,
        } => tracing::info!(client, name, admin, "joined"),
        ServerEvent::Refused {
            client,
            name,
            reason,
        } => tracing::info!(client, name, reason, "refused"),
        ServerEvent::Kicked {
            client,
            name,
            reason,
        } => tracing::info!(client, name, reason, "kicked"),
        ServerEvent::Left {
            client,
            name,
            reason,
        } => tracing::info!(client, name, reason, "left"),
        ServerEvent::TickRate {
            from_hz,
            to_hz,
            cause,
        } => tracing::info!(from_hz, to_hz, cause = cause.as_str(), "tick rate changed"),
    }
}
