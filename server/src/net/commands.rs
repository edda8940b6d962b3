//! Operator commands, one per line on the server's standard input:
//! `tick-rate HZ`, `kick ID [REASON]`, `players`, `status`, `quit`, `help`. A bad line is
//! answered with an error and changes nothing.

use std::io::BufRead;
use std::str::FromStr;

use tokio::sync::{mpsc, oneshot};

use crate::core::ClientId;

pub const USAGE: &str =
    "commands: tick-rate HZ | kick ID [REASON] | players | status | quit | help";

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OperatorCommand {
    TickRate(u32),
    Kick { client: ClientId, reason: String },
    Players,
    Status,
    Quit,
    Help,
}

/// A command and where its answer goes (`Ok`: done, with a summary).
#[derive(Debug)]
pub struct OperatorRequest {
    pub command: OperatorCommand,
    pub reply: oneshot::Sender<Result<String, String>>,
}

impl OperatorRequest {
    /// A request and the receiver of its answer.
    pub fn new(command: OperatorCommand) -> (Self, oneshot::Receiver<Result<String, String>>) {
        let (reply, answer) = oneshot::channel();
        (Self { command, reply }, answer)
    }
}

impl FromStr for OperatorCommand {
    type Err = String;

    fn from_str(line: &str) -> Result<Self, Self::Err> {
        let mut words = line.split_whitespace();
        let Some(verb) = words.next() else {
            return Err(format!("empty line ({USAGE})"));
        };
        let rest: Vec<&str> = words.collect();
        let no_arguments = |command: OperatorCommand| {
            if rest.is_empty() {
                Ok(command)
            } else {
                Err(format!("`{verb}` takes no arguments"))
            }
        };
        match verb {
            "tick-rate" => match rest.as_slice() {
                [hz] => hz
                    .parse()
                    .map(OperatorCommand::TickRate)
                    .map_err(|_| format!("tick-rate: `{hz}` is not a whole number of Hz")),
                _ => Err("usage: tick-rate HZ (e.g. tick-rate 30)".into()),
            },
            "kick" => match rest.split_first() {
                Some((id, reason)) => {
                    let client = id
                        .parse()
                        .map_err(|_| format!("kick: `{id}` is not a client id"))?;
                    let reason = if reason.is_empty() {
                        "kicked by the operator".to_string()
                    } else {
                        reason.join(" ")
                    };
                    Ok(OperatorCommand::Kick { client, reason })
                }
                None => Err("usage: kick ID [REASON]".into()),
            },
            "players" => no_arguments(OperatorCommand::Players),
            "status" => no_arguments(OperatorCommand::Status),
            "quit" => no_arguments(OperatorCommand::Quit),
            "help" => no_arguments(OperatorCommand::Help),
            other => Err(format!("unknown command `{other}` ({USAGE})")),
        }
    }
}

/// Reads commands from standard input on a thread of its own (a blocking read
/// must not hold up the runtime's shutdown): answers go to stdout, errors to
/// stderr. The thread ends at end of input or when the server is gone.
pub fn spawn_stdin_reader(requests: mpsc::Sender<OperatorRequest>) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("stdin-commands".into())
        .spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(line) = line else { return };
                if line.trim().is_empty() {
                    continue;
                }
                let command = match line.parse::<OperatorCommand>() {
                    Ok(command) => command,
                    Err(e) => {
                        eprintln!("error: {e}");
                        continue;
                    }
                };
                let (request, answer) = OperatorRequest::new(command);
                if requests.blocking_send(request).is_err() {
                    return;
                }
                match answer.blocking_recv() {
                    Ok(Ok(text)) => println!("{text}"),
                    Ok(Err(e)) => eprintln!("error: {e}"),
                    Err(_) => return,
                }
            }
        })
        .map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_parse_into_commands() {
        assert_eq!("tick-rate 30".parse(), Ok(OperatorCommand::TickRate(30)));
        assert_eq!("  status ".parse(), Ok(OperatorCommand::Status));
        assert_eq!("quit".parse(), Ok(OperatorCommand::Quit));
        assert_eq!("players".parse(), Ok(OperatorCommand::Players));
        assert_eq!(
            "kick 7 too loud".parse(),
            Ok(OperatorCommand::Kick {
                client: 7,
                reason: "too loud".into()
            })
        );
        assert_eq!(
            "kick 7".parse(),
            Ok(OperatorCommand::Kick {
                client: 7,
                reason: "kicked by the operator".into()
            })
        );
    }

    #[test]
    fn bad_lines_say_what_is_wrong() {
        let error = |line: &str| line.parse::<OperatorCommand>().expect_err(line);
        assert!(error("tick-rate fast").contains("`fast` is not a whole number"));
        assert!(error("tick-rate -5").contains("`-5`"));
        assert!(error("tick-rate").contains("usage: tick-rate HZ"));
        assert!(error("tick-rate 30 40").contains("usage"));
        assert!(error("kick").contains("usage: kick ID"));
        assert!(error("kick bob").contains("`bob` is not a client id"));
        assert!(error("status now").contains("takes no arguments"));
        assert!(error("jump").contains("unknown command `jump`"));
        assert!(error("").contains("empty line"));
    }
}
