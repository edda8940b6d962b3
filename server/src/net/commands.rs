//! Operator commands, one per line on the server's standard input:
//! `tick-rate HZ`, `kick ID [REASON]`, `players`, `status`, `quit`, `help`.
//! A bad line (unknown, malformed, not UTF-8, too long) is answered with an
//! error and changes nothing: the reader reads bytes, not text, so that no
//! input can stop it.

use std::io::{BufRead, Write};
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

/// Longest command line read; the rest of a longer line is skipped, so no
/// input can make the reader hold more than this.
pub const MAX_LINE: usize = 4096;

/// One line of input as bytes: at most [`MAX_LINE`] kept, the rest of the
/// line read and dropped; `None` at end of input.
fn read_line(input: &mut impl BufRead, line: &mut Vec<u8>) -> std::io::Result<Option<bool>> {
    line.clear();
    let mut too_long = false;
    loop {
        let available = match input.fill_buf() {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            return Ok((!line.is_empty() || too_long).then_some(too_long));
        }
        let (chunk, done) = match available.iter().position(|&b| b == b'\n') {
            Some(end) => (&available[..end], Some(end + 1)),
            None => (available, None),
        };
        let room = MAX_LINE.saturating_sub(line.len());
        too_long |= chunk.len() > room;
        line.extend_from_slice(&chunk[..chunk.len().min(room)]);
        let used = done.unwrap_or(available.len());
        input.consume(used);
        if done.is_some() {
            return Ok(Some(too_long));
        }
    }
}

/// A line of bytes as a command, or what is wrong with it.
fn parse_line(bytes: &[u8], too_long: bool) -> Option<Result<OperatorCommand, String>> {
    if too_long {
        return Some(Err(format!(
            "a line longer than {MAX_LINE} bytes ({USAGE})"
        )));
    }
    match std::str::from_utf8(bytes) {
        Ok(line) if line.trim().is_empty() => None,
        Ok(line) => Some(line.parse()),
        Err(e) => Some(Err(format!(
            "the line is not UTF-8 (byte {} of it is invalid); {USAGE}",
            e.valid_up_to() + 1
        ))),
    }
}

/// Runs the commands on `input` one line at a time: answers to `out`,
/// errors to `err`, each bad line answered once and then skipped. Ends at
/// end of input, on a read error, or when the server is gone.
pub fn serve_lines(
    mut input: impl BufRead,
    requests: &mpsc::Sender<OperatorRequest>,
    out: &mut impl Write,
    err: &mut impl Write,
) {
    let mut line = Vec::new();
    while let Ok(Some(too_long)) = read_line(&mut input, &mut line) {
        let command = match parse_line(&line, too_long) {
            None => continue,
            Some(Ok(command)) => command,
            Some(Err(e)) => {
                let _ = writeln!(err, "error: {e}");
                continue;
            }
        };
        let (request, answer) = OperatorRequest::new(command);
        if requests.blocking_send(request).is_err() {
            return;
        }
        let _ = match answer.blocking_recv() {
            Ok(Ok(text)) => writeln!(out, "{text}"),
            Ok(Err(e)) => writeln!(err, "error: {e}"),
            Err(_) => return,
        };
        let _ = out.flush();
    }
}

/// Reads commands from standard input on a thread of its own (a blocking read
/// must not hold up the runtime's shutdown): answers go to stdout, errors to
/// stderr. The thread ends at end of input or when the server is gone.
pub fn spawn_stdin_reader(requests: mpsc::Sender<OperatorRequest>) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("stdin-commands".into())
        .spawn(move || {
            let stdin = std::io::stdin().lock();
            serve_lines(
                stdin,
                &requests,
                &mut std::io::stdout(),
                &mut std::io::stderr(),
            );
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

    /// The reader over `input` against a server that answers every
    /// command with its debug form: what it wrote to stdout and stderr.
    fn run(input: &[u8]) -> (String, String) {
        let (requests, mut commands) = mpsc::channel::<OperatorRequest>(4);
        let server = std::thread::spawn(move || {
            while let Some(request) = commands.blocking_recv() {
                let _ = request.reply.send(Ok(format!("ok {:?}", request.command)));
            }
        });
        let (mut out, mut err) = (Vec::new(), Vec::new());
        serve_lines(input, &requests, &mut out, &mut err);
        drop(requests);
        server.join().expect("the answering thread");
        (
            String::from_utf8(out).expect("UTF-8"),
            String::from_utf8(err).expect("UTF-8"),
        )
    }

    #[test]
    fn any_bytes_are_answered_and_the_reader_carries_on() {
        let mut input = b"status\n\xff\xfe bad\n\nkick 3 \xc3\n".to_vec();
        input.extend(std::iter::repeat_n(b'x', 3 * MAX_LINE));
        input.extend_from_slice(b"\njump\nquit");
        let (out, err) = run(&input);
        assert_eq!(out, "ok Status\nok Quit\n", "{err}");
        let errors: Vec<&str> = err.lines().collect();
        assert_eq!(errors.len(), 4, "{err}");
        assert!(errors[0].contains("not UTF-8 (byte 1"), "{err}");
        assert!(errors[1].contains("not UTF-8 (byte 8"), "{err}");
        assert!(errors[2].contains("longer than 4096 bytes"), "{err}");
        assert!(errors[3].contains("unknown command `jump`"), "{err}");
    }
}
