//! What a frame takes and gives: the player's [`Controls`] going into
//! [`ClientCore::update`](super::ClientCore::update) (which probes the round
//! trip, sends the inputs of every server tick that fell due and predicts
//! them) and the [`View`] a renderer draws, from
//! [`ClientCore::view`](super::ClientCore::view).

use super::interpolation::{RenderedBody, RenderedParticle};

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
