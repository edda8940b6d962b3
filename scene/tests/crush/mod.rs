//! The crushed balloon, measured: a balloon settled 2 s on the ground, then
//! stepped 3 s under a heavy plate, then 1 s with the plate lifted away.
//! Shared by `tests/balloon.rs` and `examples/balloon_crush.rs`, so the
//! test's bounds and the example's table are one measurement.
//!
//! A speed is a position change over a whole step (what a viewer at the
//! tick rate sees) or over a 0.1 s window (how far a particle travels), never
//! a substep's displacement over `h`: that reads the same jitter faster the
//! finer the stepping.

use quiver_physics::builders::{self, BalloonDesc};
use quiver_physics::{DQuat, DVec3, Material, ParticleId, World, WorldSettings};
use quiver_scene::{BodySpec, Scene};

/// The window of the travel speed (s).
pub const WINDOW: f64 = 0.1;

/// The fastest particle of a set, over whole steps and over windows (m/s).
#[derive(Clone, Copy, Debug, Default)]
pub struct Fastest {
    pub step: f64,
    pub window: f64,
}

/// What the crush did: the fastest skin and plate particles while crushed,
/// the volume's worst relative error from the first second on, and the
/// volume (a fraction of the rest volume) 1 s after the plate is lifted.
#[derive(Clone, Copy, Debug)]
pub struct Crush {
    pub skin: Fastest,
    pub plate: Fastest,
    pub worst: f64,
    pub freed: f64,
}

/// The enclosed volume of the world's one volume constraint.
fn volume(world: &World) -> f64 {
    let volumes = world.constraints().volume.as_ref().expect("a balloon");
    volumes.volume(0, world.particles())
}

/// The largest distance any of `ids` moved from `before` to `now`, over `span` s.
fn speed(before: &[DVec3], now: &[DVec3], ids: &[ParticleId], span: f64) -> f64 {
    ids.iter()
        .map(|p| (now[p.index()] - before[p.index()]).length() / span)
        .fold(0.0, f64::max)
}

/// The balloon of `scene` (its one balloon body).
pub fn scene_balloon(scene: &Scene) -> BalloonDesc {
    scene
        .bodies()
        .iter()
        .find_map(|b| match &b.spec {
            BodySpec::Balloon(desc) => Some(*desc),
            _ => None,
        })
        .expect("a balloon body")
}

/// The crush's world: on a grounded world at `settings` and `dt`, `balloon`
/// settled for 2 s, then a 1.2 m square, 0.1 m thick plate of `mass` kg whose
/// underside is `gap` m above the top of the skin's particles. Returns the
/// world, the balloon's particles and the plate's.
fn balloon_under_plate(
    balloon: &BalloonDesc,
    settings: WorldSettings,
    dt: f64,
    mass: f64,
    gap: f64,
) -> (World, Vec<ParticleId>, Vec<ParticleId>) {
    let mut world = builders::grounded_world_with(settings, dt).expect("world");
    let skin = builders::balloon(&mut world, balloon, None)
        .expect("balloon")
        .particles;
    for _ in 0..(2.0 / dt).round() as usize {
        world.step();
    }
    let radius = world.particles().radii()[skin[0].index()];
    let top = skin
        .iter()
        .map(|&p| world.position(p).expect("skin").y + radius)
        .fold(f64::NEG_INFINITY, f64::max);
    let first = world.particle_count();
    let half = DVec3::new(0.6, 0.05, 0.6);
    let centre = DVec3::new(0.0, top + gap + half.y, 0.0);
    world
        .add_box(centre, half, DQuat::IDENTITY, mass, Material::default())
        .expect("plate");
    let plate = (first..world.particle_count())
        .map(|i| ParticleId(i as u32))
        .collect();
    (world, skin, plate)
}

/// The crush of `balloon` under a plate of `mass` kg dropped from `gap` m,
/// at `settings`.
pub fn crush(
    balloon: &BalloonDesc,
    settings: WorldSettings,
    dt: f64,
    mass: f64,
    gap: f64,
) -> Crush {
    let (mut world, balloon, plate) = balloon_under_plate(balloon, settings, dt, mass, gap);
    let rest = world
        .constraints()
        .volume
        .as_ref()
        .expect("a balloon")
        .constraints()[0]
        .rest_volume;
    let per_second = (1.0 / dt).round() as usize;
    let window = (WINDOW / dt).round() as usize;
    let (mut skin, mut weight, mut worst) = (Fastest::default(), Fastest::default(), 0.0f64);
    let mut window_start = world.particles().positions().to_vec();
    for step in 0..3 * per_second {
        let before = world.particles().positions().to_vec();
        world.step();
        let now = world.particles().positions();
        skin.step = skin.step.max(speed(&before, now, &balloon, dt));
        weight.step = weight.step.max(speed(&before, now, &plate, dt));
        if (step + 1) % window == 0 {
            let span = window as f64 * dt;
            skin.window = skin.window.max(speed(&window_start, now, &balloon, span));
            weight.window = weight.window.max(speed(&window_start, now, &plate, span));
            window_start = now.to_vec();
        }
        if step >= per_second {
            worst = worst.max((volume(&world) / rest - 1.0).abs());
        }
    }
    for &p in &plate {
        let lifted = world.position(p).expect("plate") + DVec3::Y * 5.0;
        world.teleport(p, lifted).expect("lift");
        world.set_mass(p, 0.0).expect("hold the plate up there");
    }
    for _ in 0..per_second {
        world.step();
    }
    Crush {
        skin,
        plate: weight,
        worst,
        freed: volume(&world) / rest,
    }
}
