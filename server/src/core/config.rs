//! Server settings: what an operator chooses.

use std::time::Duration;

use quiver_physics::DVec3;
use quiver_protocol::avatar::AvatarSpec;
use quiver_scene::{AvatarShape, Scene};

use super::limits::RateLimits;

/// The player avatar: a sphere that inputs push around, and where it appears.
#[derive(Clone, Debug, PartialEq)]
pub struct AvatarConfig {
    pub spec: AvatarSpec,
    /// Where players appear, used in turn (then spiralling outwards).
    pub spawn: Vec<DVec3>,
}

impl Default for AvatarConfig {
    fn default() -> Self {
        Self {
            spec: AvatarSpec::default(),
            spawn: vec![DVec3::new(0.0, 1.0, 0.0)],
        }
    }
}

/// Everything the server core needs besides the world.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerConfig {
    pub tick_hz: u32,
    pub snapshot_hz: u32,
    pub max_clients: usize,
    /// A session with no traffic for this long is dropped.
    pub idle_timeout: Duration,
    /// A connection that has not been welcomed this long after opening is
    /// closed, so that trickled or never-finished `Hello`s cannot hold slots.
    pub hello_timeout: Duration,
    /// Most steps one `tick` call runs to catch up; the rest of the backlog is
    /// dropped, so an overloaded server slows down instead of spiralling.
    pub max_catch_up: u32,
    /// Lower the tick rate by itself when ticks overrun their budget, and raise
    /// it back (up to `tick_hz`) when load falls.
    pub adaptive_tick_rate: bool,
    pub min_tick_hz: u32,
    /// How often the server sends its tick-time statistics to clients.
    pub stats_interval: Duration,
    pub avatar: AvatarConfig,
    /// Per-connection traffic budgets.
    pub limits: RateLimits,
    /// Each client's snapshot bandwidth (kbit/s of datagram bytes); 0: no limit.
    pub client_kbps: u32,
    /// Entities farther than this from a client's avatar are sent to it
    /// rarely (m); 0: no limit; `None`: the scene's (its `[network]
    /// interest_radius`, or one from its size: [`super::interest`]).
    pub interest_radius: Option<f64>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            tick_hz: 60,
            snapshot_hz: 30,
            max_clients: 1024,
            idle_timeout: Duration::from_secs(10),
            hello_timeout: Duration::from_secs(5),
            max_catch_up: 4,
            adaptive_tick_rate: true,
            min_tick_hz: 15,
            stats_interval: Duration::from_secs(1),
            avatar: AvatarConfig::default(),
            limits: RateLimits::default(),
            client_kbps: 256,
            interest_radius: None,
        }
    }
}

/// A bad setting.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("invalid server setting `{field}`: {reason}")]
pub struct ConfigError {
    pub field: &'static str,
    pub reason: String,
}

impl ServerConfig {
    /// These settings with `scene`'s own: its avatar template (size, mass,
    /// spawn points; a capsule is approximated by a sphere of its radius),
    /// its player limit over `max_clients`, and its interest radius unless
    /// one is set (else the core derives one from the scene's size).
    pub fn apply_scene(&mut self, scene: &Scene) -> Result<(), ConfigError> {
        if let Some(template) = scene.avatar() {
            self.avatar.spec.radius = match template.shape {
                AvatarShape::Sphere { radius } | AvatarShape::Capsule { radius, .. } => radius,
            };
            self.avatar.spec.mass = template.mass;
            self.avatar.spawn = template.spawn.clone();
            self.max_clients = self.max_clients.min(template.max_players as usize);
        }
        self.interest_radius = self.interest_radius.or(scene.interest_radius());
        self.validate()
    }

    /// Bits a client may be sent per snapshot under `client_kbps` (`None`: no limit).
    pub fn snapshot_budget_bits(&self) -> Option<f64> {
        (self.client_kbps > 0)
            .then(|| f64::from(self.client_kbps) * 1000.0 / f64::from(self.snapshot_hz.max(1)))
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let fail = |field, reason: String| Err(ConfigError { field, reason });
        if let Some(radius) = self.interest_radius
            && !(radius.is_finite() && radius >= 0.0)
        {
            return fail(
                "interest_radius",
                format!("{radius} must be a non-negative number of metres"),
            );
        }
        if !(1..=1000).contains(&self.tick_hz) {
            return fail("tick_hz", format!("{} is not in 1..=1000", self.tick_hz));
        }
        if !(1..=self.tick_hz).contains(&self.snapshot_hz) {
            return fail(
                "snapshot_hz",
                format!(
                    "{} must be between 1 and the tick rate ({})",
                    self.snapshot_hz, self.tick_hz
                ),
            );
        }
        if !(1..=self.tick_hz).contains(&self.min_tick_hz) {
            return fail(
                "min_tick_hz",
                format!("{} must be between 1 and tick_hz", self.min_tick_hz),
            );
        }
        if self.max_clients == 0 || self.max_clients > 100_000 {
            return fail(
                "max_clients",
                format!("{} is not in 1..=100000", self.max_clients),
            );
        }
        if self.max_catch_up == 0 {
            return fail("max_catch_up", "must be at least 1".into());
        }
        let l = &self.limits;
        for (field, value) in [
            ("limits.inputs_per_sec", l.inputs_per_sec),
            ("limits.bytes_per_sec", l.bytes_per_sec),
            ("limits.malformed_per_sec", l.malformed_per_sec),
        ] {
            if value == 0 {
                return fail(field, "must be at least 1".into());
            }
        }
        let a = &self.avatar.spec;
        for (field, value) in [
            ("avatar.radius", a.radius),
            ("avatar.mass", a.mass),
            ("avatar.move_force", a.move_force),
            ("avatar.max_speed", a.max_speed),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return fail(field, format!("{value} must be a positive number"));
            }
        }
        for (field, value) in [
            ("avatar.jump_speed", a.jump_speed),
            ("avatar.grab_reach", a.grab_reach),
            ("avatar.grab_stiffness", a.grab_stiffness),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return fail(field, format!("{value} must be a non-negative number"));
            }
        }
        if self.avatar.spawn.is_empty() || self.avatar.spawn.iter().any(|p| !p.is_finite()) {
            return fail(
                "avatar.spawn",
                "needs at least one finite spawn point".into(),
            );
        }
        Ok(())
    }
}
