//! The server's world as this client receives it: the jitter buffer of
//! snapshots ([`SnapshotBuffer`]), the server's clock estimated from their
//! arrivals ([`TimeSync`]) and the interpolation that shows remote bodies at
//! `server time - delay` ([`Interpolator`]).

use std::time::Duration;

use quiver_protocol::datagram::SnapshotHeader;

use super::interpolation::{self, Interpolator, RenderedBody, RenderedParticle};
use super::snapshots::SnapshotBuffer;
use super::timesync::TimeSync;
use super::update::View;

#[derive(Debug, Default)]
pub struct Remote {
    pub snapshots: SnapshotBuffer,
    /// The clock and the interpolation, once playing.
    pub sync: Option<TimeSync>,
    pub interpolator: Option<Interpolator>,
}

impl Remote {
    /// One snapshot part at `now` into the buffer; a new tick's first part
    /// moves the clock and the interpolation. Whether the snapshot is now
    /// complete, and its server time when it is a new one.
    pub fn receive(
        &mut self,
        now: Duration,
        header: SnapshotHeader,
        payload: &[u8],
    ) -> (bool, Option<f64>) {
        let (tick, time) = (header.tick, header.time);
        let first_of_tick = self.snapshots.get(tick).is_none();
        let complete = self.snapshots.insert(now, header, payload);
        if !(first_of_tick && self.snapshots.get(tick).is_some()) {
            return (complete, None);
        }
        if let Some(sync) = &mut self.sync {
            sync.on_snapshot(now, tick, time);
        }
        if let Some(interpolator) = &mut self.interpolator {
            interpolator.on_snapshot(now, time);
        }
        (complete, Some(time))
    }

    /// A new round-trip sample.
    pub fn on_rtt(&mut self, now: Duration, rtt: Duration) {
        if let Some(sync) = &mut self.sync {
            sync.on_rtt(now, rtt);
        }
    }

    /// The server's step changed to `dt` from `tick` on.
    pub fn on_tick_rate(&mut self, tick: u64, dt: f64) {
        if let Some(sync) = &mut self.sync {
            sync.on_tick_rate(tick, dt);
        }
    }

    /// The server time remote state is shown at, for local time `now`.
    pub fn render_time(&self, now: Duration) -> Option<f64> {
        let arrival = self.sync.as_ref()?.arrival_time(now)?;
        Some(arrival - self.delay().unwrap_or(0.0))
    }

    /// The interpolation delay (s), once playing.
    pub fn delay(&self) -> Option<f64> {
        self.interpolator.as_ref().map(Interpolator::delay)
    }

    /// Particle `index` interpolated at `now`.
    pub fn particle_at(&self, now: Duration, index: u32) -> Option<RenderedParticle> {
        interpolation::particle_at(&self.snapshots, self.render_time(now)?, index)
    }

    /// Rigid body `id` interpolated at `now`.
    pub fn body_at(&self, now: Duration, id: u32) -> Option<RenderedBody> {
        interpolation::body_at(&self.snapshots, self.render_time(now)?, id)
    }

    /// Everything at `now`, with the own avatar (particle `own`) as `avatar`.
    pub fn view(&self, now: Duration, own: Option<u32>, avatar: Option<RenderedParticle>) -> View {
        let Some(render_time) = self.render_time(now) else {
            return View::default();
        };
        let delay = self.delay().unwrap_or(0.0);
        View::at(&self.snapshots, render_time, delay, own, avatar)
    }
}
