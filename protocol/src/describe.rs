//! The static description of a world that a `Welcome` carries: what each
//! particle is, how they are linked, which form bodies. Positions that never
//! change (immovable particles) are here once instead of in every snapshot.

use serde::{Deserialize, Serialize};

use quiver_physics::World;
use quiver_physics::bodies::BodyKind;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneDescription {
    pub particle_count: u32,
    pub radius: Vec<f32>,
    /// Immovable particles and where they are.
    pub fixed: Vec<(u32, [f32; 3])>,
    /// Pairs joined by distance-like constraints (for drawing ropes and cloth).
    pub links: Vec<(u32, u32)>,
    pub bodies: Vec<BodyDescription>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyDescription {
    pub id: u32,
    pub kind: BodyKind,
    pub particles: Vec<u32>,
    /// For rigid bodies: each particle's offset in the body frame.
    pub rest: Option<Vec<[f32; 3]>>,
}

impl SceneDescription {
    /// Describes `world` as it is now.
    pub fn of(world: &World) -> Self {
        let particles = world.particles();
        let fixed = particles
            .inverse_masses()
            .iter()
            .enumerate()
            .filter(|(_, w)| **w == 0.0)
            .map(|(i, _)| {
                let p = particles.positions()[i];
                (i as u32, [p.x as f32, p.y as f32, p.z as f32])
            })
            .collect();
        let store = world.constraints();
        let mut links = Vec::new();
        for set in [
            store.distance.as_ref().map(|s| s.constraints()),
            store.max_distance.as_ref().map(|s| s.constraints()),
        ]
        .into_iter()
        .flatten()
        {
            links.extend(set.iter().map(|c| (c.a, c.b)));
        }
        let bodies = world
            .bodies()
            .iter()
            .map(|(id, body)| BodyDescription {
                id: id.0,
                kind: body.kind,
                particles: body.particles.clone(),
                rest: body.rigid.as_ref().map(|r| {
                    r.rest
                        .iter()
                        .map(|v| [v.x as f32, v.y as f32, v.z as f32])
                        .collect()
                }),
            })
            .collect();
        Self {
            particle_count: particles.len() as u32,
            radius: particles.radii().iter().map(|&r| r as f32).collect(),
            fixed,
            links,
            bodies,
        }
    }
}
