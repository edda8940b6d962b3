//! Ropes of rods and chains of links: a line of particles from `start` to
//! `end`, joined by distance constraints (a rope of rigid rods: it keeps its
//! length, bends at every particle) or max_distance constraints (a chain: its
//! links can fold and go slack, never stretch).

use glam::DVec3;

use super::{Built, check_count, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;

/// How consecutive particles are joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Link {
    /// `|a - b| = length`: a rod.
    Rod,
    /// `|a - b| <= length`: a link that can fold.
    Chain,
}

/// A rope or chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RopeDesc {
    pub start: DVec3,
    pub end: DVec3,
    /// Number of links; the rope has `segments + 1` particles.
    pub segments: usize,
    /// Total mass of the movable particles (kg).
    pub mass: f64,
    /// Collision radius of every particle (0: no particle collisions).
    pub particle_radius: f64,
    pub link: Link,
    /// Chains only: each link is `(1 + slack)` times the straight spacing.
    pub slack: f64,
    /// Makes the first particle immovable.
    pub pin_start: bool,
    /// Makes the last particle immovable.
    pub pin_end: bool,
    /// Long-range attachments (Kim, Chentanez and Müller 2012): every
    /// particle is also kept within its rest path length of each pinned end
    /// (a [`World::add_max_distance`] from the pin). Gauss-Seidel carries a
    /// load along a chain one link per iteration, so a weight much heavier
    /// than the links stretches it; an attachment holds the weight from the
    /// immovable pin in one projection, whatever the mass ratio. Off by
    /// default: a rope pinned taut at both ends then cannot sag at all.
    pub long_range: bool,
}

impl RopeDesc {
    /// A straight rope of rods, nothing pinned, no radius.
    pub fn new(start: DVec3, end: DVec3, segments: usize, mass: f64) -> Self {
        Self {
            start,
            end,
            segments,
            mass,
            particle_radius: 0.0,
            link: Link::Rod,
            slack: 0.0,
            pin_start: false,
            pin_end: false,
            long_range: false,
        }
    }
}

/// Builds a rope or chain and registers it as a body (`Rope` or `Chain`).
pub fn rope_body(
    world: &mut World,
    desc: &RopeDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    finite_vec("rope start", desc.start)?;
    finite_vec("rope end", desc.end)?;
    check_count("rope segments", desc.segments, (1, 1 << 20), "1 to 1048576")?;
    check_mass(desc.mass)?;
    in_range(
        "rope slack",
        desc.slack,
        0.0,
        10.0,
        "0 to 10 (a fraction of the spacing)",
    )?;
    let spacing = (desc.end - desc.start).length() / desc.segments as f64;
    if !(spacing > 0.0) {
        return Err(PhysicsError::InvalidConstraint {
            kind: "rope",
            reason: "start and end are the same point".into(),
        });
    }
    let count = desc.segments + 1;
    let pinned = |i: usize| (i == 0 && desc.pin_start) || (i == count - 1 && desc.pin_end);
    let movable = (0..count).filter(|&i| !pinned(i)).count().max(1);
    let each = desc.mass / movable as f64;
    let mut ids = Vec::with_capacity(count);
    for i in 0..count {
        let position = desc.start.lerp(desc.end, i as f64 / desc.segments as f64);
        let mass = if pinned(i) { 0.0 } else { each };
        let particle = ParticleDesc::new(position, mass).with_radius(desc.particle_radius);
        ids.push(world.add_particle(particle)?);
    }
    for pair in ids.windows(2) {
        match desc.link {
            Link::Rod => world.add_distance(pair[0], pair[1], Some(spacing))?,
            Link::Chain => {
                world.add_max_distance(pair[0], pair[1], Some(spacing * (1.0 + desc.slack)))?
            }
        };
    }
    if desc.long_range {
        let link = match desc.link {
            Link::Rod => spacing,
            Link::Chain => spacing * (1.0 + desc.slack),
        };
        for (pin, pinned_here) in [(0, desc.pin_start), (count - 1, desc.pin_end)] {
            if !pinned_here {
                continue;
            }
            for i in (0..count).filter(|&i| !pinned(i)) {
                world.add_max_distance(ids[pin], ids[i], Some(link * pin.abs_diff(i) as f64))?;
            }
        }
    }
    let kind = match desc.link {
        Link::Rod => BodyKind::Rope,
        Link::Chain => BodyKind::Chain,
    };
    let body = world.add_body(kind, &ids, None)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: ids,
    })
}

/// A chain of `segments` rods hanging from `start` along `direction`, each
/// `segment_length` long; `mass` per particle. The first particle is pinned
/// (immovable) when `pin_start`. Returns the particles in order.
pub fn rope(
    world: &mut World,
    start: DVec3,
    direction: DVec3,
    segments: usize,
    segment_length: f64,
    mass: f64,
    pin_start: bool,
) -> Result<Vec<ParticleId>, PhysicsError> {
    let direction = direction.normalize_or(DVec3::X);
    let movable = segments + usize::from(!pin_start);
    let desc = RopeDesc {
        pin_start,
        ..RopeDesc::new(
            start,
            start + direction * (segment_length * segments as f64),
            segments,
            mass * movable as f64,
        )
    };
    Ok(rope_body(world, &desc, None)?.particles)
}
