//! What a frame takes and gives: the player's [`Controls`] going into
//! [`ClientCore::update`](super::ClientCore::update) (which probes the round
//! trip, sends the inputs of every server tick that fell due and predicts
//! them) and the [`View`] a renderer draws, from
//! [`ClientCore::view`](super::ClientCore::view).

use super::interpolation::{self, RenderedBody, RenderedParticle};
use super::snapshots::SnapshotBuffer;

/// What the player wants this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Controls {
    /// Wanted direction on the ground (x, z; y is ignored), length <= 1.
    pub movement: [f32; 3],
    pub jump: bool,
    pub grab: bool,
}

/// The world as a renderer draws it at one local time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct View {
    /// The server time remote bodies are shown at.
    pub render_time: f64,
    /// How far that is behind the newest arrivals (s).
    pub delay: f64,
    pub bodies: Vec<RenderedBody>,
    /// Free particles, without the own avatar.
    pub particles: Vec<RenderedParticle>,
    /// The own avatar: predicted (with its smoothed correction) or interpolated.
    pub avatar: Option<RenderedParticle>,
}

impl View {
    /// The remote bodies and particles of `snapshots` at `render_time`,
    /// `delay` behind the newest arrivals, with the own avatar (particle
    /// `own`) shown as `avatar` instead of interpolated.
    pub(crate) fn at(
        snapshots: &SnapshotBuffer,
        render_time: f64,
        delay: f64,
        own: Option<u32>,
        avatar: Option<RenderedParticle>,
    ) -> Self {
        View {
            render_time,
            delay,
            bodies: interpolation::bodies_at(snapshots, render_time),
            particles: interpolation::particles_at(snapshots, render_time)
                .into_iter()
                .filter(|p| Some(p.index) != own)
                .collect(),
            avatar,
        }
    }
}

/// Server time between snapshots: the snapshot period, rounded up to whole ticks.
pub fn snapshot_spacing(snapshot_hz: u32, dt: f64) -> f64 {
    if snapshot_hz == 0 || dt <= 0.0 {
        return 1.0 / 30.0;
    }
    let ticks = (1.0 / f64::from(snapshot_hz) / dt - 1e-9).ceil().max(1.0);
    ticks * dt
}

#[cfg(test)]
mod tests {
    use super::snapshot_spacing;

    #[test]
    fn spacing_rounds_up_to_ticks() {
        assert!((snapshot_spacing(30, 1.0 / 60.0) - 1.0 / 30.0).abs() < 1e-12);
        assert!((snapshot_spacing(25, 1.0 / 60.0) - 3.0 / 60.0).abs() < 1e-12);
        assert!((snapshot_spacing(60, 1.0 / 30.0) - 1.0 / 30.0).abs() < 1e-12);
    }
}
