//! Smoothing the visible correction after a reconciliation.
//!
//! When a rewind and replay moves the predicted avatar, the renderer should not
//! see the jump. The difference goes into an offset added to the shown
//! position, and the offset fades: small errors (up to `hold_below`, too small
//! to notice) are held and bled off slowly, larger ones are blended away over a
//! few frames, and an error beyond `snap_above` (a teleport, a respawn) is
//! taken at once, since blending it would only show a slide through the world.

use quiver_physics::DVec3;

/// How corrections are shown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoothingConfig {
    /// Offsets up to this length fade with `slow_time_constant` (m).
    pub hold_below: f64,
    /// Offsets beyond this are dropped at once: the view snaps (m).
    pub snap_above: f64,
    /// Time constant of a small offset's fade (s).
    pub slow_time_constant: f64,
    /// Time constant of a larger offset's fade (s).
    pub fast_time_constant: f64,
}

impl Default for SmoothingConfig {
    fn default() -> Self {
        Self {
            hold_below: 0.02,
            snap_above: 2.0,
            slow_time_constant: 0.5,
            fast_time_constant: 0.1,
        }
    }
}

/// The offset between what is shown and what is predicted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Correction {
    config: SmoothingConfig,
    offset: DVec3,
    snaps: u64,
    largest_step: f64,
}

impl Correction {
    pub fn new(config: SmoothingConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    pub fn config(&self) -> SmoothingConfig {
        self.config
    }

    /// Added to the predicted position to get the shown one.
    pub fn offset(&self) -> DVec3 {
        self.offset
    }

    /// The largest movement of the shown position that was a correction
    /// (one fade step, or a snap) rather than motion (m).
    pub fn largest_step(&self) -> f64 {
        self.largest_step
    }

    /// How many corrections were too large to blend.
    pub fn snaps(&self) -> u64 {
        self.snaps
    }

    /// The prediction moved by `-delta` under the shown position: keep showing
    /// the old place, then fade toward the new one.
    pub fn absorb(&mut self, delta: DVec3) {
        if !delta.is_finite() {
            return;
        }
        self.offset += delta;
        if self.offset.length() > self.config.snap_above {
            self.largest_step = self.largest_step.max(self.offset.length());
            self.offset = DVec3::ZERO;
            self.snaps += 1;
        }
    }

    /// Drops the offset (the prediction restarted from the server's state).
    pub fn clear(&mut self) {
        self.offset = DVec3::ZERO;
    }

    /// Fades the offset over `elapsed` seconds.
    pub fn advance(&mut self, elapsed: f64) {
        if elapsed <= 0.0 || !elapsed.is_finite() {
            return;
        }
        let tau = if self.offset.length() <= self.config.hold_below {
            self.config.slow_time_constant
        } else {
            self.config.fast_time_constant
        };
        let before = self.offset;
        self.offset *= (-elapsed / tau).exp();
        if self.offset.length() < 1e-6 {
            self.offset = DVec3::ZERO;
        }
        self.largest_step = self.largest_step.max((before - self.offset).length());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_error_is_blended_over_a_few_frames() {
        let mut c = Correction::default();
        c.absorb(DVec3::new(0.5, 0.0, 0.0));
        assert_eq!(
            c.offset().x,
            0.5,
            "nothing moves at the moment of correction"
        );
        for _ in 0..30 {
            c.advance(1.0 / 60.0);
        }
        let largest_step = c.largest_step();
        // Within half a second it is down to the small band, held there to fade slowly.
        assert!(
            c.offset().length() <= SmoothingConfig::default().hold_below,
            "{}",
            c.offset()
        );
        assert!(largest_step < 0.5 * 0.2, "a frame moved {largest_step} m");
    }

    #[test]
    fn a_small_error_fades_slowly_and_a_huge_one_snaps() {
        let mut c = Correction::default();
        c.absorb(DVec3::new(0.01, 0.0, 0.0));
        c.advance(0.1);
        assert!(c.offset().x > 0.008, "{}", c.offset().x);
        c.absorb(DVec3::new(5.0, 0.0, 0.0));
        assert_eq!(c.offset(), DVec3::ZERO);
        assert_eq!(c.snaps(), 1);
    }
}
