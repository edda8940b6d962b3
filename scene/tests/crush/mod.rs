//! The crushed balloon, measured: a balloon settled 2 s on the ground, then
//! stepped 3 s under a heavy plate, then 1 s with the plate lifted away.
//! Shared by `tests/balloon.rs` and `examples/balloon_crush.rs`, so the
//! test's bounds and the example's table are one measurement.
//!
//! A speed is a position change over a whole step (what a viewer at the
//! tick rate sees) or over a 0.1 s window (how far a particle travels), never
//! a substep's displacement over `h`: that reads the same jitter faster the
//! finer the stepping.
//!
//! Each step is also measured against what the gas's volume asks of the
//! skin ([`Step`]). The plate sweeps `A v` a second (`A` its contact patch
//! projected on its underside, `v` how fast it comes down), which the free
//! skin must sweep back outwards. Squashed affinely, a balloon of radius `R` and
//! height `H` keeps `V ∝ R² H`, so its rim moves out at `dR/dt = R v / (2H)`,
//! and a skin point carried down at the plate's speed while moving out with
//! the rim moves at `√(v² + (R v / 2H)²)`: the bound. The skin outruns the
//! plate only where that bound does, a bulge faster than the plate only once
//! `R > 2H`.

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

/// One step of the crush against what the volume requires of the skin (the
/// module's notes). Speeds in m/s, areas in m².
#[derive(Clone, Copy, Debug, Default)]
pub struct Step {
    /// The plate's fastest particle.
    pub plate: f64,
    /// How fast the plate comes down (its particles' mean; negative going up).
    pub descent: f64,
    /// The skin touching the plate, projected on its underside.
    pub contact: f64,
    /// The skin touching neither the plate nor the ground.
    pub free: f64,
    /// The mean outward speed the free skin needs to give back the volume
    /// the plate sweeps: `contact × descent / free`.
    pub outward: f64,
    /// The rim's outward speed of the affine squash, `R / (2H) × descent`.
    pub rim: f64,
    /// `√(plate² + rim²)`.
    pub bound: f64,
    /// The fastest skin particle: its speed, its parts along its outward
    /// normal and along the skin, whether it is one of the icosphere's
    /// five-linked vertices and whether it touches the plate.
    pub skin: f64,
    pub normal: f64,
    pub along: f64,
    pub five_linked: bool,
    pub on_plate: bool,
    /// The plate's tilt (rad).
    pub tilt: f64,
}

/// What the crush did: the fastest skin and plate particles while crushed,
/// the volume's worst relative error from the first second on, the volume
/// (a fraction of the rest volume) 1 s after the plate is lifted, every
/// crushed step against the volume's bound, how deep any skin particle's
/// sphere got into the ground or under the plate into it (m), and how far
/// any skin particle got from the skin's centre beyond the skin's reach
/// (m; negative: short of it).
#[derive(Clone, Debug)]
pub struct Crush {
    pub skin: Fastest,
    pub plate: Fastest,
    pub worst: f64,
    pub freed: f64,
    pub steps: Vec<Step>,
    pub outside: f64,
    pub reach: f64,
}

impl Crush {
    /// The worst step against the volume's bound: the skin's speed over the
    /// largest bound of the last [`WINDOW`] s (a skin that takes a few steps
    /// to follow the plate is not thrown), and never a bound below
    /// [`SETTLING`]. That ratio and the step.
    pub fn worst_over_bound(&self, dt: f64) -> (f64, Step) {
        let window = ((WINDOW / dt).round() as usize).max(1);
        (0..self.steps.len())
            .map(|k| {
                let recent = &self.steps[k.saturating_sub(window - 1)..=k];
                let bound = recent.iter().map(|s| s.bound).fold(SETTLING, f64::max);
                (self.steps[k].skin / bound, self.steps[k])
            })
            .fold((0.0, Step::default()), |a, b| if b.0 > a.0 { b } else { a })
    }
}

impl Step {
    /// The step as a line of the example's table.
    pub fn row(&self) -> String {
        format!(
            "plate {:.2} m/s (down {:.2}, tilted {:.2} rad), contact {:.2} m², free skin \
             {:.2} m², outward {:.2} m/s, rim {:.2} m/s, bound {:.2} m/s; skin {:.2} m/s \
             ({:.2} out, {:.2} along the skin{}{})",
            self.plate,
            self.descent,
            self.tilt,
            self.contact,
            self.free,
            self.outward,
            self.rim,
            self.bound,
            self.skin,
            self.normal,
            self.along,
            if self.five_linked {
                ", five-linked"
            } else {
                ""
            },
            if self.on_plate { ", on the plate" } else { "" },
        )
    }
}

/// The slowest bound a step is held to (m/s), 4 mm a step at 60 Hz, a
/// sixteenth of a skin particle's radius: the skin settling under a plate
/// at rest, nothing thrown.
pub const SETTLING: f64 = 0.25;

/// How close (m) a skin particle's sphere must come to the plate or the
/// ground to count as touching it.
const TOUCH: f64 = 2.0e-3;

/// What the measure needs of the skin: its triangles (indices into the
/// skin's particles), each vertex's link count, the particles' radius, and
/// the farthest a skin particle can get from the skin's centre (m): its
/// meridian laid flat, `π r (1 + slack) / 2`.
struct Shape {
    triangles: Vec<[u32; 3]>,
    links: Vec<usize>,
    radius: f64,
    reach: f64,
}

impl Shape {
    fn of(balloon: &BalloonDesc, radius: f64) -> Self {
        let (vertices, triangles) = builders::icosphere(balloon.subdivisions);
        let mut links = vec![0; vertices.len()];
        triangles
            .iter()
            .flatten()
            .for_each(|&v| links[v as usize] += 1);
        Self {
            triangles,
            links,
            radius,
            reach: std::f64::consts::FRAC_PI_2 * balloon.radius * (1.0 + balloon.slack),
        }
    }

    /// Per vertex: a third of its triangles' area vectors (its share of the
    /// area, along its outward normal).
    fn areas(&self, now: &[DVec3], skin: &[ParticleId]) -> Vec<DVec3> {
        let mut out = vec![DVec3::ZERO; skin.len()];
        for &[a, b, c] in &self.triangles {
            let at = |i: u32| now[skin[i as usize].index()];
            let third = (at(b) - at(a)).cross(at(c) - at(a)) / 6.0;
            for v in [a, b, c] {
                out[v as usize] += third;
            }
        }
        out
    }
}

/// The plate's underside, tilted or not: its centre, upward normal and two
/// edges, from the box's bottom corners (particles 0, 1, 4 and 5 of
/// `add_box`'s eight).
struct Underside {
    point: DVec3,
    up: DVec3,
    edges: [DVec3; 2],
}

impl Underside {
    fn of(now: &[DVec3], plate: &[ParticleId]) -> Self {
        let corner = |k: usize| now[plate[k].index()];
        let point = (corner(0) + corner(1) + corner(4) + corner(5)) / 4.0;
        let normal = (corner(5) - corner(0))
            .cross(corner(1) - corner(4))
            .normalize();
        Self {
            point,
            up: if normal.y < 0.0 { -normal } else { normal },
            edges: [corner(1) - corner(0), corner(4) - corner(0)],
        }
    }

    /// How far a sphere of `radius` at `x` is below the plane (m; negative:
    /// into the plate).
    fn clearance(&self, x: DVec3, radius: f64) -> f64 {
        (self.point - x).dot(self.up) - radius
    }

    /// Whether `x` lies under the plate, within its edges.
    fn covers(&self, x: DVec3) -> bool {
        let d = x - self.point;
        self.edges
            .iter()
            .all(|e| 2.0 * d.dot(*e).abs() <= e.length_squared())
    }

    /// The plane's height over the ground's point below `x`.
    fn height_over(&self, x: DVec3) -> f64 {
        let d = x - self.point;
        self.point.y - (d.x * self.up.x + d.z * self.up.z) / self.up.y
    }
}

/// One crushed step, from the positions `before` and `now` (see [`Step`]).
fn measure(
    before: &[DVec3],
    now: &[DVec3],
    skin: &[ParticleId],
    plate: &[ParticleId],
    shape: &Shape,
    dt: f64,
) -> Step {
    let underside = Underside::of(now, plate);
    let on_plate = |x: DVec3| underside.covers(x) && underside.clearance(x, shape.radius) <= TOUCH;
    let areas = shape.areas(now, skin);
    let (mut contact, mut free) = (0.0, 0.0);
    for (p, area) in skin.iter().zip(&areas) {
        let x = now[p.index()];
        if on_plate(x) {
            contact += area.dot(underside.up);
        } else if x.y - shape.radius > TOUCH {
            free += area.length();
        }
    }
    let descent = plate
        .iter()
        .map(|p| before[p.index()].y - now[p.index()].y)
        .sum::<f64>()
        / (plate.len() as f64 * dt);
    let centre = skin.iter().map(|p| now[p.index()]).sum::<DVec3>() / skin.len() as f64;
    let spread = skin
        .iter()
        .map(|p| {
            let d = now[p.index()] - centre;
            d.x.hypot(d.z)
        })
        .fold(0.0, f64::max);
    let rim = spread / (2.0 * underside.height_over(centre)) * descent.max(0.0);
    let plate_speed = speed(before, now, plate, dt);
    let (fastest, skin_speed) = skin
        .iter()
        .enumerate()
        .map(|(k, p)| (k, (now[p.index()] - before[p.index()]).length() / dt))
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let x = now[skin[fastest].index()];
    let moved = (x - before[skin[fastest].index()]) / dt;
    let normal = areas[fastest].normalize_or_zero();
    Step {
        plate: plate_speed,
        descent,
        contact,
        free,
        outward: if free > 0.0 {
            (contact * descent).max(0.0) / free
        } else {
            0.0
        },
        rim,
        bound: plate_speed.hypot(rim),
        skin: skin_speed,
        normal: moved.dot(normal),
        along: moved.reject_from_normalized(normal).length(),
        five_linked: shape.links[fastest] == 5,
        on_plate: on_plate(x),
        tilt: underside.up.y.clamp(-1.0, 1.0).acos(),
    }
}

/// How far (m) any skin particle's sphere reaches below the ground or, under
/// the plate, into it, and how far any particle is from the skin's centre
/// beyond `shape.reach`.
fn escape(now: &[DVec3], skin: &[ParticleId], plate: &[ParticleId], shape: &Shape) -> (f64, f64) {
    let underside = Underside::of(now, plate);
    let centre = skin.iter().map(|p| now[p.index()]).sum::<DVec3>() / skin.len() as f64;
    skin.iter()
        .fold((0.0f64, f64::NEG_INFINITY), |(out, far), p| {
            let x = now[p.index()];
            let below = shape.radius - x.y;
            let into = if underside.covers(x) {
                -underside.clearance(x, shape.radius)
            } else {
                0.0
            };
            (
                out.max(below).max(into),
                far.max((x - centre).length() - shape.reach),
            )
        })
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
    let (mut world, skin_ids, plate) = balloon_under_plate(balloon, settings, dt, mass, gap);
    let shape = Shape::of(balloon, world.particles().radii()[skin_ids[0].index()]);
    let balloon = skin_ids;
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
    let (mut steps, mut outside, mut reach) = (Vec::new(), 0.0f64, f64::NEG_INFINITY);
    for step in 0..3 * per_second {
        let before = world.particles().positions().to_vec();
        world.step();
        let now = world.particles().positions();
        steps.push(measure(&before, now, &balloon, &plate, &shape, dt));
        let (out, far) = escape(now, &balloon, &plate, &shape);
        outside = outside.max(out);
        reach = reach.max(far);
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
        steps,
        outside,
        reach,
    }
}
