//! One admin request (`quiver-client admin`): a session that presents the
//! server's admin token in `Hello`, sends one [`AdminCommand`] once
//! welcomed, waits for the [`AdminReply`](quiver_protocol::control::ServerControl::AdminReply)
//! and leaves. Every wait is bounded.

use std::time::Duration;

use quiver_protocol::control::AdminCommand;

use super::connection::{ConnectOptions, Connection};
use super::error::NetError;
use crate::core::ClientEvent;

/// What an admin request can fail at besides the connection.
#[derive(Debug, thiserror::Error)]
pub enum AdminError {
    #[error(transparent)]
    Net(#[from] NetError),
    #[error("the server closed the session: {0}")]
    Closed(String),
    #[error("no answer within {} s", .0.as_secs_f64())]
    Timeout(Duration),
    #[error("the server refused: {0}")]
    Refused(String),
}

/// Connects with `options` (its token: the admin token), sends `command`
/// and returns the server's answer.
pub async fn request(
    options: ConnectOptions,
    command: AdminCommand,
    timeout: Duration,
) -> Result<String, AdminError> {
    let mut connection = Connection::connect(options).await?;
    let answer = tokio::time::timeout(timeout, async {
        let mut sent = false;
        while let Some(event) = connection.next_event().await {
            match event {
                ClientEvent::Welcome { .. } if !sent => {
                    connection.admin(command.clone());
                    sent = true;
                }
                ClientEvent::AdminReply { ok: true, text } => return Ok(text),
                ClientEvent::AdminReply { ok: false, text } => {
                    return Err(AdminError::Refused(text));
                }
                ClientEvent::Closed { reason } => return Err(AdminError::Closed(reason)),
                _ => {}
            }
        }
        Err(AdminError::Closed("the connection ended".into()))
    })
    .await
    .unwrap_or(Err(AdminError::Timeout(timeout)));
    connection.leave().await;
    answer
}
