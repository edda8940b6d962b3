//! The operator's views of a running server as text, the same for the
//! `status` and `players` commands on standard input and for an admin
//! session's `Status` and `Players` (so both say the same thing).

use super::ServerCore;
use super::session::Phase;

/// One line: the tick and its rate, players, connections, tick cost, and
/// every counter by name, the core's and then `driver`'s (the admission
/// gate's, which only the driver sees; an admin session's reply, made in the
/// core, has none).
pub fn status_line(core: &ServerCore, driver: &[(&'static str, u64)]) -> String {
    let ms = core.tick_ms_total();
    let counters: Vec<String> = core
        .counters()
        .named()
        .iter()
        .chain(driver)
        .map(|(name, value)| format!("{name}={value}"))
        .collect();
    format!(
        "status: tick {} at {} Hz, {} players, {} connections, tick p50 {:.3} ms p99 {:.3} ms; \
         counters: {}",
        core.tick_count(),
        core.tick_hz(),
        core.players(),
        core.clients().count(),
        ms.quantile(0.5),
        ms.quantile(0.99),
        counters.join(" "),
    )
}

/// A heading, then one line per session: its id (what `kick` takes), its
/// name, its state, and `admin` for admin sessions.
pub fn player_lines(core: &ServerCore) -> String {
    let mut ids: Vec<_> = core.clients().collect();
    ids.sort_unstable();
    let mut text = format!(
        "players: {} of {}, {} connections",
        core.players(),
        core.max_clients(),
        ids.len()
    );
    for id in ids {
        let Some(session) = core.session(id) else {
            continue;
        };
        let state = match session.phase {
            Phase::Connecting => "connecting",
            Phase::Playing => "playing",
        };
        let name = if session.name.is_empty() {
            "-"
        } else {
            &session.name
        };
        let admin = if session.admin { " admin" } else { "" };
        text.push_str(&format!("\n  {id} {name} {state}{admin}"));
    }
    text
}
