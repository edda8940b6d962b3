//! What the page draws, described once: every particle's radius, where the
//! immovable ones are, the links of ropes and cloth, each body (its kind,
//! name, particles, rigid rest offsets and hull faces, and the surface
//! triangles its links close), the static colliders, and which particles are
//! players' avatars. Sent as JSON before any frame; frames then carry only
//! what moves ([`crate::frame`]).
//!
//! It is built from the [`World`] itself rather than from the scene file, so
//! that what the page shows is what the engine runs (the avatar pool, bodies
//! the builders made, planes from constraints and from colliders alike).

use std::collections::{BTreeSet, HashSet};
use std::ops::Range;

use quiver_physics::{DVec3, Shape, World};
use quiver_protocol::snapshot::quantize::POSITION_STEP;
use serde::Serialize;

/// Everything static the page needs, as JSON.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewScene {
    pub name: String,
    pub particle_count: u32,
    /// The metres of one unit of a frame's quantised positions.
    pub position_step: f64,
    pub radius: Vec<f32>,
    /// Immovable particles and where they are (parked avatars excluded).
    pub fixed: Vec<(u32, [f32; 3])>,
    /// Pairs joined by distance-like constraints, except those inside one
    /// rigid body (its hull is drawn instead).
    pub links: Vec<(u32, u32)>,
    pub bodies: Vec<ViewBody>,
    pub colliders: Vec<ViewCollider>,
    pub avatars: Option<ViewAvatars>,
    /// A box around everything but the avatars' parking, for the camera.
    pub bounds: [[f32; 3]; 2],
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewBody {
    pub id: u32,
    /// The engine's kind, snake case (`box`, `rope`, `cloth`, ...).
    pub kind: String,
    pub name: Option<String>,
    pub particles: Vec<u32>,
    /// Rigid bodies: each particle's offset in the body frame, so that a
    /// frame's pose places them.
    pub rest: Option<Vec<[f32; 3]>>,
    /// Rigid hulls: faces as indices into `particles` (3 or 4 each).
    pub faces: Vec<Vec<u32>>,
    /// Soft surfaces (cloth, balloon skins): triangles of world particle
    /// indices whose three edges are all links.
    pub triangles: Vec<[u32; 3]>,
}

/// A static collider, in the engine's terms.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum ViewCollider {
    Plane {
        point: [f32; 3],
        normal: [f32; 3],
    },
    Box {
        center: [f32; 3],
        /// x, y, z, w.
        rotation: [f32; 4],
        half_extents: [f32; 3],
    },
    Capsule {
        a: [f32; 3],
        b: [f32; 3],
        radius: f32,
    },
    Sphere {
        center: [f32; 3],
        radius: f32,
    },
}

/// Players' avatars: the particles of the server's pool, drawn as the
/// spheres the engine moves whenever a frame places them (a parked avatar
/// is in no frame).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewAvatars {
    pub first: u32,
    pub count: u32,
    pub radius: f32,
}

fn f3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl ViewScene {
    /// Describes `world`; `avatars` are the pool's particles (a server's),
    /// left out of the bounds.
    pub fn of(world: &World, name: &str, avatars: Range<u32>) -> Self {
        let particles = world.particles();
        let is_avatar = |i: u32| avatars.contains(&i);
        let fixed: Vec<(u32, [f32; 3])> = particles
            .inverse_masses()
            .iter()
            .enumerate()
            .filter(|&(i, w)| *w == 0.0 && !is_avatar(i as u32))
            .map(|(i, _)| (i as u32, f3(particles.positions()[i])))
            .collect();
        let store = world.constraints();
        let mut links: Vec<(u32, u32)> = Vec::new();
        if let Some(set) = &store.distance {
            links.extend(set.constraints().iter().map(|c| (c.a, c.b)));
        }
        if let Some(set) = &store.max_distance {
            links.extend(set.constraints().iter().map(|c| (c.a, c.b)));
        }
        let mut rigid_of = vec![u32::MAX; particles.len()];
        for (id, body) in world.bodies().iter() {
            if body.rigid.is_some() {
                for &p in &body.particles {
                    rigid_of[p as usize] = id.0;
                }
            }
        }
        let inside_rigid = |(a, b): (u32, u32)| {
            rigid_of[a as usize] != u32::MAX && rigid_of[a as usize] == rigid_of[b as usize]
        };
        let bodies = world
            .bodies()
            .iter()
            .map(|(id, body)| ViewBody {
                id: id.0,
                kind: serde_json::to_value(body.kind)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default(),
                name: body.name.clone(),
                particles: body.particles.clone(),
                rest: body
                    .rigid
                    .as_ref()
                    .map(|r| r.rest.iter().map(|&v| f3(v)).collect()),
                faces: body
                    .rigid
                    .as_ref()
                    .map(|r| r.faces.iter().map(|f| f.vertices().to_vec()).collect())
                    .unwrap_or_default(),
                triangles: if body.rigid.is_some() {
                    Vec::new()
                } else {
                    surface(&body.particles, &links)
                },
            })
            .collect();
        let links: Vec<(u32, u32)> = links.into_iter().filter(|&l| !inside_rigid(l)).collect();
        let mut colliders: Vec<ViewCollider> = Vec::new();
        if let Some(planes) = &store.plane {
            colliders.extend(planes.planes().map(|p| ViewCollider::Plane {
                point: f3(p.point),
                normal: f3(p.normal),
            }));
        }
        if let Some(statics) = &store.static_contact {
            colliders.extend(statics.colliders().iter().map(|(shape, _)| collider(shape)));
        }
        let avatars = (!avatars.is_empty()).then(|| ViewAvatars {
            first: avatars.start,
            count: avatars.end - avatars.start,
            radius: particles.radii()[avatars.start as usize] as f32,
        });
        let bounds = bounds(world, &colliders, &is_avatar);
        Self {
            name: name.to_string(),
            particle_count: particles.len() as u32,
            position_step: POSITION_STEP,
            radius: particles.radii().iter().map(|&r| r as f32).collect(),
            fixed,
            links,
            bodies,
            colliders,
            avatars,
            bounds,
        }
    }

    /// Widens the bounds to hold every position of `frames` (quantised, as
    /// in a frame), so that a replay's camera sees the whole run.
    pub fn include(&mut self, positions: impl Iterator<Item = [i32; 3]>) {
        let [mut lo, mut hi] = self.bounds;
        for p in positions {
            for k in 0..3 {
                let v = (f64::from(p[k]) * self.position_step) as f32;
                lo[k] = lo[k].min(v);
                hi[k] = hi[k].max(v);
            }
        }
        self.bounds = [lo, hi];
    }

    /// The description as the JSON text the page reads.
    pub fn to_json(&self) -> String {
        // A tree of numbers, strings and lists: serialising it cannot fail.
        serde_json::to_string(self).unwrap_or_else(|_| "{}".to_string())
    }
}

fn collider(shape: &Shape) -> ViewCollider {
    match *shape {
        Shape::HalfSpace { point, normal } => ViewCollider::Plane {
            point: f3(point),
            normal: f3(normal),
        },
        Shape::Box {
            center,
            rotation,
            half_extents,
        } => ViewCollider::Box {
            center: f3(center),
            rotation: rotation.to_array().map(|v| v as f32),
            half_extents: f3(half_extents),
        },
        Shape::Capsule { a, b, radius } => ViewCollider::Capsule {
            a: f3(a),
            b: f3(b),
            radius: radius as f32,
        },
        Shape::Sphere { center, radius } => ViewCollider::Sphere {
            center: f3(center),
            radius: radius as f32,
        },
    }
}

/// The triangles among `particles` whose three edges are all links: the
/// surface of a cloth (its structural and shear rods) or a balloon's skin.
fn surface(particles: &[u32], links: &[(u32, u32)]) -> Vec<[u32; 3]> {
    let members: HashSet<u32> = particles.iter().copied().collect();
    let mut edges: HashSet<(u32, u32)> = HashSet::new();
    let mut neighbours: std::collections::HashMap<u32, BTreeSet<u32>> = Default::default();
    for &(a, b) in links {
        if a != b && members.contains(&a) && members.contains(&b) {
            edges.insert((a.min(b), a.max(b)));
            neighbours.entry(a).or_default().insert(b);
            neighbours.entry(b).or_default().insert(a);
        }
    }
    let mut triangles = Vec::new();
    let mut sorted: Vec<&(u32, u32)> = edges.iter().collect();
    sorted.sort_unstable();
    for &&(a, b) in &sorted {
        let (Some(na), Some(nb)) = (neighbours.get(&a), neighbours.get(&b)) else {
            continue;
        };
        for &c in na.intersection(nb) {
            if c > b {
                triangles.push([a, b, c]);
            }
        }
    }
    triangles
}

/// Everything but the avatars and the infinite planes, widened a little;
/// a unit box round the origin for an empty world.
fn bounds(
    world: &World,
    colliders: &[ViewCollider],
    is_avatar: &dyn Fn(u32) -> bool,
) -> [[f32; 3]; 2] {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let particles = world.particles();
    for (i, (&p, &r)) in particles
        .positions()
        .iter()
        .zip(particles.radii())
        .enumerate()
    {
        if !is_avatar(i as u32) {
            lo = lo.min(p - DVec3::splat(r));
            hi = hi.max(p + DVec3::splat(r));
        }
    }
    for c in colliders {
        let (centre, reach) = match *c {
            ViewCollider::Plane { .. } => continue,
            ViewCollider::Box {
                center,
                half_extents,
                ..
            } => (
                center,
                DVec3::from(half_extents.map(f64::from)).length() as f32,
            ),
            ViewCollider::Capsule { a, b, radius } => {
                let (a, b) = (DVec3::from(a.map(f64::from)), DVec3::from(b.map(f64::from)));
                lo = lo.min(a.min(b) - DVec3::splat(f64::from(radius)));
                hi = hi.max(a.max(b) + DVec3::splat(f64::from(radius)));
                continue;
            }
            ViewCollider::Sphere { center, radius } => (center, radius),
        };
        let centre = DVec3::from(centre.map(f64::from));
        let reach = DVec3::splat(f64::from(reach));
        lo = lo.min(centre - reach);
        hi = hi.max(centre + reach);
    }
    if !(lo.x <= hi.x) {
        lo = DVec3::splat(-1.0);
        hi = DVec3::splat(1.0);
    }
    // What falls lands on the planes: the box reaches down (or across) to
    // where its centre meets each of them.
    let centre = (lo + hi) / 2.0;
    for c in colliders {
        if let ViewCollider::Plane { point, normal } = *c {
            let (point, normal) = (
                DVec3::from(point.map(f64::from)),
                DVec3::from(normal.map(f64::from)),
            );
            let foot = centre - normal * (centre - point).dot(normal);
            if foot.distance(centre) < 1e3 {
                lo = lo.min(foot);
                hi = hi.max(foot);
            }
        }
    }
    [f3(lo), f3(hi)]
}
