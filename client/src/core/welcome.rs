//! What a `Welcome` starts: the clock sync at the server's tick, the jitter
//! buffer at the snapshot spacing, and (with prediction on) the own avatar's
//! prediction world.
//!
//! The server's scene is parsed and built once, here: the whole world gives
//! the count of the scene's own particles (the players' avatars follow them
//! in snapshots), and is itself the prediction world when the whole scene is
//! predicted; predicting the players or the avatar only builds the scene's
//! static part from the same parse instead.

use quiver_physics::World;
use quiver_protocol::control::Welcome;
use quiver_scene::{Scene, SceneError};

use super::correction::SmoothingConfig;
use super::interpolation::Interpolator;
use super::own_avatar::OwnAvatar;
use super::prediction::{PredictionError, PredictionScope, Predictor};
use super::timesync::TimeSync;
use super::update::snapshot_spacing;

/// The parts of a session that play starts.
#[derive(Debug)]
pub struct Started {
    pub sync: TimeSync,
    pub interpolator: Interpolator,
    /// Particles of the scene itself, when it builds here.
    pub scene_particles: Option<u32>,
    /// The predicted avatar, or why prediction could not start (`None` when
    /// it is off).
    pub own: Option<Result<OwnAvatar, PredictionError>>,
}

/// What `welcome` starts, predicting `prediction` (`None`: no prediction)
/// with `smoothing`.
pub fn start(
    welcome: &Welcome,
    prediction: Option<PredictionScope>,
    smoothing: SmoothingConfig,
) -> Started {
    let (scene_particles, world) = build(&welcome.scene_source, prediction);
    let own = world.map(|world| {
        let mut predictor = Predictor::new(
            world?,
            welcome.dt,
            welcome.avatar,
            welcome.avatar_spec,
            prediction.unwrap_or_default(),
            scene_particles.unwrap_or(u32::MAX),
        )?;
        predictor.set_smoothing(smoothing);
        Ok(OwnAvatar::new(predictor))
    });
    Started {
        sync: TimeSync::new(welcome.tick, welcome.dt),
        interpolator: Interpolator::new(snapshot_spacing(welcome.snapshot_hz, welcome.dt)),
        scene_particles,
        own,
    }
}

/// The scene's particle count and, for `scope`, the prediction world.
fn build(
    source: &str,
    scope: Option<PredictionScope>,
) -> (Option<u32>, Option<Result<World, SceneError>>) {
    let scene = match Scene::from_str(source, "the server's scene") {
        Ok(scene) => scene,
        Err(e) => return (None, scope.map(|_| Err(e))),
    };
    let whole = scene.build();
    let particles = whole.as_ref().ok().map(|w| w.particle_count() as u32);
    let world = scope.map(|scope| match scope {
        PredictionScope::Scene => whole,
        PredictionScope::Players | PredictionScope::Avatar => scene.static_only().build(),
    });
    (particles, world)
}
