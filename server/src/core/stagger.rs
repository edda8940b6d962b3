//! When each playing client's snapshot goes: a snapshot period spans
//! `tick_hz / snapshot_hz` ticks (rounded up, at least one), and each client
//! is given one of them, its *phase*, so that every tick chooses and encodes
//! for about `1 / k` of the clients instead of one tick in `k` doing all of
//! them (the tick's peak, and its p99, follow the snapshot work, not the
//! step).
//!
//! A period's length is read from the tick rate when it starts and holds to
//! its end, so a rate change (the adaptive rate's or `SetTickRate`'s) takes
//! effect at the next period: every client present at a period's start is
//! served exactly once in it, whatever the rates on either side (the
//! period that straddles a change lasts its ticks at both rates). When the
//! length changes, phases are dealt again in session order (`i mod k`);
//! otherwise a client keeps its phase for as long as it plays, and a client
//! without one (just welcomed, or on a phase the period no longer has) gets
//! the least loaded one, the soonest first among equals, so joins fill the
//! holes that leaves made. Phases are counted again at each period's start,
//! which is where leaves are noticed.
//!
//! Everything here follows the session order and the tick count, never the
//! clock or the thread count, so the same sessions are served on the same
//! ticks in every run.

use super::sessions::Sessions;

/// One step's place in the snapshot schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Turn {
    /// The tick of its period this step is (0: the period's first).
    pub phase: u32,
    /// Ticks in this period.
    pub ticks: u32,
    /// Periods started so far, this one included (never 0): what each
    /// client's choices advance by, once per snapshot it is sent.
    pub round: u32,
    /// Playing clients on this phase.
    pub clients: u32,
}

impl Turn {
    /// Whether this step begins a period.
    pub fn starts_period(&self) -> bool {
        self.phase == 0
    }
}

/// The snapshot period in force and how its clients are spread over it.
#[derive(Debug, Default)]
pub struct Stagger {
    /// Ticks in the current period (0: none started yet).
    ticks: u32,
    /// The current period's tick that the next step is.
    next: u32,
    round: u32,
    /// Playing clients per phase, counted at the period's start and as
    /// newcomers are placed.
    load: Vec<u32>,
}

/// Ticks in a snapshot period at these rates: `tick_hz / snapshot_hz`
/// rounded up (so snapshots are never more frequent than `snapshot_hz`),
/// at least one.
pub fn ticks_per_period(tick_hz: u32, snapshot_hz: u32) -> u32 {
    tick_hz.div_ceil(snapshot_hz.max(1)).max(1)
}

impl Stagger {
    /// The next step's turn, at `tick_hz` now: a new period starts when the
    /// last one is over, and with `staggered`, every playing client without
    /// a phase is given one (without, every client is served on the
    /// period's first tick and phases are not dealt).
    pub fn next_turn(
        &mut self,
        tick_hz: u32,
        snapshot_hz: u32,
        sessions: &mut Sessions,
        staggered: bool,
    ) -> Turn {
        if self.next == 0 {
            self.start_period(ticks_per_period(tick_hz, snapshot_hz), sessions, staggered);
        }
        let phase = self.next;
        if staggered {
            self.place_newcomers(phase, sessions);
        }
        self.next = (self.next + 1) % self.ticks;
        let clients = if staggered {
            self.load[phase as usize]
        } else if phase == 0 {
            sessions.players() as u32
        } else {
            0
        };
        Turn {
            phase,
            ticks: self.ticks,
            round: self.round,
            clients,
        }
    }

    /// The next step starts a period (a resumed world's first snapshot is
    /// due at once).
    pub fn restart(&mut self) {
        self.next = 0;
    }

    fn start_period(&mut self, ticks: u32, sessions: &mut Sessions, staggered: bool) {
        self.round = self.round.wrapping_add(1).max(1);
        let dealt_again = ticks != self.ticks;
        self.ticks = ticks;
        self.load.clear();
        self.load.resize(ticks as usize, 0);
        if !staggered {
            return;
        }
        for (i, session) in sessions.playing_mut().enumerate() {
            if dealt_again {
                session.snapshot_phase = Some(i as u32 % ticks);
            }
            match session.snapshot_phase {
                Some(q) if q < ticks => self.load[q as usize] += 1,
                _ => session.snapshot_phase = None,
            }
        }
    }

    /// Gives each playing client without a phase the least loaded one,
    /// the soonest from `phase` on among equals.
    fn place_newcomers(&mut self, phase: u32, sessions: &mut Sessions) {
        let ticks = self.ticks;
        for session in sessions.playing_mut() {
            if session.snapshot_phase.is_some() {
                continue;
            }
            let soonest = (0..ticks).map(|d| (phase + d) % ticks);
            let Some(best) = soonest.min_by_key(|&q| self.load[q as usize]) else {
                continue;
            };
            self.load[best as usize] += 1;
            session.snapshot_phase = Some(best);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};
    use std::time::Duration;

    use quiver_protocol::PROTOCOL_VERSION;
    use quiver_protocol::control::ClientControl;
    use quiver_scene::{Scene, library};

    use super::*;
    use crate::core::{ClientId, ServerConfig, ServerCore, Transmit};

    #[test]
    fn a_period_rounds_up_and_is_never_empty() {
        assert_eq!(ticks_per_period(60, 30), 2);
        assert_eq!(ticks_per_period(30, 30), 1);
        assert_eq!(ticks_per_period(45, 30), 2);
        assert_eq!(ticks_per_period(100, 30), 4);
        assert_eq!(ticks_per_period(20, 30), 1);
        assert_eq!(ticks_per_period(60, 0), 60);
    }

    /// The playground on the server's defaults (60 Hz ticks, 30 Hz
    /// snapshots, a budget and the scene's interest radius).
    fn server() -> ServerCore {
        let source = library::builtin("playground").expect("the playground is built in");
        let scene = Scene::from_str(source, "playground").expect("it loads");
        let mut config = ServerConfig::default();
        config.apply_scene(&scene).expect("its settings hold");
        config.max_clients = 16;
        config.adaptive_tick_rate = false;
        let world = scene.build().expect("it builds");
        ServerCore::new(config, source.to_string(), world).expect("a server")
    }

    fn join(server: &mut ServerCore, name: &str) -> ClientId {
        let client = server.connect(Duration::ZERO, 1200);
        let hello = ClientControl::Hello {
            version: PROTOCOL_VERSION,
            name: name.to_string(),
            token: None,
        };
        server.handle_control(Duration::ZERO, client, hello);
        client
    }

    /// One step: the clients it sent a snapshot to.
    fn step(server: &mut ServerCore) -> BTreeSet<ClientId> {
        server.step_once();
        let mut served = BTreeSet::new();
        while let Some(t) = server.poll_transmit() {
            if let Transmit::Datagram { client, .. } = t {
                served.insert(client);
            }
        }
        served
    }

    /// Steps through periods of `ticks` each (`periods` of them), checking
    /// that every one of `clients` is served exactly once in each and
    /// that each tick serves its share; returns each client's tick within
    /// the period.
    fn periods(
        server: &mut ServerCore,
        ticks: u32,
        periods: usize,
        clients: &[ClientId],
    ) -> BTreeMap<ClientId, u32> {
        let share = clients.len().div_ceil(ticks as usize);
        let mut phases = BTreeMap::new();
        for period in 0..periods {
            let mut times = BTreeMap::<ClientId, u32>::new();
            for phase in 0..ticks {
                let served = step(server);
                let n = served.len();
                assert!(
                    n + 1 >= share && n <= share,
                    "period {period} tick {phase} of {ticks}: {n} served, not ~{share}"
                );
                for client in served {
                    *times.entry(client).or_default() += 1;
                    let seen = *phases.entry(client).or_insert(phase);
                    assert_eq!(seen, phase, "client {client} moved off its phase");
                }
            }
            for client in clients {
                let got = times.get(client).copied().unwrap_or(0);
                assert_eq!(
                    got, 1,
                    "client {client}: {got} snapshots in period {period}"
                );
            }
        }
        phases
    }

    /// A client that falls silent is sent one snapshot in
    /// [`PROBE_PERIODS`] periods once [`QUIET_AFTER`] has passed, and every
    /// period again from the tick after it is heard; a client heard all
    /// along is served every period throughout.
    #[test]
    fn a_silent_client_is_sent_probes_until_it_is_heard_again() {
        use crate::core::snapshots::{PROBE_PERIODS, QUIET_AFTER};
        let mut server = server();
        let heard = join(&mut server, "heard");
        let silent = join(&mut server, "silent");
        while server.poll_transmit().is_some() {}
        let mut clock = Clock::default();
        // Both heard for half a second, then only `heard` for 3.5 s.
        clock.run(&mut server, 30, &[heard, silent]);
        let fell_silent = clock.now;
        clock.run(&mut server, 210, &[heard]);
        let quiet_end = clock.now;
        let quiet_from = fell_silent + QUIET_AFTER + TICK;
        let periods = ((quiet_end - quiet_from).as_secs_f64() * 30.0).round() as usize;
        assert_eq!(clock.sent(heard, quiet_from, quiet_end), periods);
        let probes = clock.sent(silent, quiet_from, quiet_end);
        let expected = periods / PROBE_PERIODS as usize;
        assert!(
            (expected..=expected + 1).contains(&probes),
            "{probes} snapshots in {periods} quiet periods, not one in {PROBE_PERIODS}"
        );
        assert_eq!(
            clock.sent(silent, fell_silent, fell_silent + QUIET_AFTER),
            15,
            "at the full rate until quiet"
        );
        // Heard again: every period.
        clock.run(&mut server, 60, &[heard, silent]);
        assert_eq!(clock.sent(silent, quiet_end, clock.now), 30);
    }

    const TICK: Duration = Duration::from_nanos(1_000_000_000 / 60);

    /// Time, and when each client was sent a snapshot datagram.
    #[derive(Default)]
    struct Clock {
        now: Duration,
        sent: BTreeMap<ClientId, Vec<Duration>>,
    }

    impl Clock {
        /// `ticks` ticks of 1/60 s on the server's own clock, each after a
        /// ping from each of `ping`.
        fn run(&mut self, server: &mut ServerCore, ticks: u32, ping: &[ClientId]) {
            for _ in 0..ticks {
                self.now += TICK;
                for &client in ping {
                    server.handle_control(self.now, client, ClientControl::Ping { nonce: 1 });
                }
                server.tick(self.now);
                while let Some(t) = server.poll_transmit() {
                    if let Transmit::Datagram { client, .. } = t {
                        self.sent.entry(client).or_default().push(self.now);
                    }
                }
            }
        }

        /// Snapshot datagrams `client` was sent in `(from, to]`.
        fn sent(&self, client: ClientId, from: Duration, to: Duration) -> usize {
            self.sent.get(&client).map_or(0, |times| {
                times.iter().filter(|&&t| t > from && t <= to).count()
            })
        }
    }

    #[test]
    fn each_client_gets_one_snapshot_a_period_on_its_phase_across_rate_changes() {
        let mut server = server();
        let mut clients: Vec<ClientId> = (0..10)
            .map(|i| join(&mut server, &format!("p{i}")))
            .collect();
        while server.poll_transmit().is_some() {}
        let phases = periods(&mut server, 2, 5, &clients);
        let on_first = phases.values().filter(|&&p| p == 0).count();
        assert_eq!(on_first, 5, "half the clients on each tick: {phases:?}");

        // A newcomer takes a phase at once and keeps the halves even; a
        // leave is noticed at the next period's start.
        clients.push(join(&mut server, "late"));
        periods(&mut server, 2, 3, &clients);
        let gone = clients.remove(0);
        server.disconnect(gone, "test");
        periods(&mut server, 2, 3, &clients);

        // 60 Hz to 30 Hz in the middle of a period: that period ends as
        // it began, then every tick is a period serving everyone.
        step(&mut server);
        server.set_tick_rate(30).expect("30 Hz is a rate");
        let rest = step(&mut server);
        assert!(
            !rest.is_empty(),
            "the period's second tick still serves its clients"
        );
        periods(&mut server, 1, 4, &clients);

        // And back: phases dealt again, half on each tick.
        server.set_tick_rate(60).expect("60 Hz is a rate");
        let phases = periods(&mut server, 2, 4, &clients);
        let on_first = phases.values().filter(|&&p| p == 0).count();
        assert_eq!(on_first, clients.len().div_ceil(2), "{phases:?}");
    }
}
