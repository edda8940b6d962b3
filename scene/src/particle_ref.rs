//! A body's particle named by a constraint or spring: `{ body = "crate",
//! particle = 3 }` or, for a box, `particle = "+x-y+z"`. The body is found when
//! the scene is parsed; the index is checked against the particles the body
//! made once it is built, since only the builder knows how many it makes.

use std::ops::Range;

use super::SceneError;
use super::format::{BodyParticleRef, BodyRef, LocalRef};
use super::model::ParticleSlot;
use super::model_bodies::SceneBody;
use super::resolve::Resolver;
use quiver_physics::ParticleId;

/// The index of a box's corner from its name: a sign and an axis for each of
/// x, y, z in the box's own frame (`"-x-y-z"` is corner 0, `"+x+y+z"` corner 7),
/// the order `World::add_box` makes them in.
fn corner_index(name: &str) -> Option<u32> {
    let bytes = name.as_bytes();
    if bytes.len() != 6 {
        return None;
    }
    let mut index = 0;
    for (bit, axis) in [b'x', b'y', b'z'].into_iter().enumerate() {
        let (sign, letter) = (bytes[2 * bit], bytes[2 * bit + 1]);
        if letter != axis {
            return None;
        }
        match sign {
            b'+' => index |= 1 << bit,
            b'-' => {}
            _ => return None,
        }
    }
    Some(index)
}

impl Resolver<'_> {
    /// `{ body, particle }` at `field`: the body must exist (by a name only one
    /// body has, or by index); a corner name needs a box.
    pub(super) fn body_particle(
        &self,
        field: &str,
        r: &BodyParticleRef,
    ) -> Result<ParticleSlot, SceneError> {
        let count = self.bodies.len();
        let body = match &r.body {
            BodyRef::Index(i) if (*i as usize) < count => *i as usize,
            BodyRef::Index(i) => {
                return Err(self.error(
                    field,
                    match count {
                        0 => format!("body index {i} is out of range: the scene has no bodies"),
                        n => format!(
                            "body index {i} is out of range: the scene has {n} bodies (0 to {})",
                            n - 1
                        ),
                    },
                ));
            }
            BodyRef::Name(name) => {
                let mut named = (0..count).filter(|&b| self.bodies[b].name.as_ref() == Some(name));
                match (named.next(), named.next()) {
                    (Some(b), None) => b,
                    (None, _) => {
                        return Err(self.error(field, format!("no body is named \"{name}\"")));
                    }
                    (Some(first), Some(second)) => {
                        return Err(self.error(
                            field,
                            format!(
                                "body name \"{name}\" is ambiguous: body[{first}] and \
                                 body[{second}] both have it; name the body by its index"
                            ),
                        ));
                    }
                }
            }
        };
        let index = match &r.particle {
            LocalRef::Index(k) => *k,
            LocalRef::Corner(corner) => {
                let label = self.body_label(body);
                if !self.bodies[body].is_box {
                    return Err(self.error(
                        field,
                        format!(
                            "corner \"{corner}\": only a box's particles have corner names, \
                             and {label} is not a box; give the particle's index"
                        ),
                    ));
                }
                corner_index(corner).ok_or_else(|| {
                    self.error(
                        field,
                        format!(
                            "\"{corner}\" is not a corner of box {label}: a corner is a sign \
                             and an axis for each of x, y and z, from \"-x-y-z\" to \"+x+y+z\""
                        ),
                    )
                })?
            }
        };
        Ok(ParticleSlot::Body { body, index })
    }

    /// `body "crate" (body[2])`, or `body[2]` when it has no name.
    fn body_label(&self, body: usize) -> String {
        label(self.bodies[body].name.as_deref(), body)
    }
}

fn label(name: Option<&str>, body: usize) -> String {
    match name {
        Some(name) => format!("body \"{name}\" (body[{body}])"),
        None => format!("body[{body}]"),
    }
}

/// The built world's id of `slot`, given the particles each body made
/// (`made[b]`); the reason when the index is beyond them.
pub(super) fn built_id(
    slot: ParticleSlot,
    bodies: &[SceneBody],
    made: &[Range<u32>],
) -> Result<ParticleId, String> {
    match slot {
        ParticleSlot::File(id) => Ok(id),
        ParticleSlot::Body { body, index } => {
            let range = made.get(body).cloned().unwrap_or(0..0);
            let n = range.len();
            if (index as usize) < n {
                return Ok(ParticleId(range.start + index));
            }
            let name = label(bodies.get(body).and_then(|b| b.name.as_deref()), body);
            Err(match n {
                0 => {
                    format!("particle {index} of {name} is out of range: the body has no particles")
                }
                n => format!(
                    "particle {index} of {name} is out of range: the body has {n} particles (0 to {})",
                    n - 1
                ),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::corner_index;

    #[test]
    fn corner_names_follow_the_order_boxes_are_made_in() {
        assert_eq!(corner_index("-x-y-z"), Some(0));
        assert_eq!(corner_index("+x-y-z"), Some(1));
        assert_eq!(corner_index("-x+y-z"), Some(2));
        assert_eq!(corner_index("-x-y+z"), Some(4));
        assert_eq!(corner_index("+x+y+z"), Some(7));
        for bad in ["", "+x+y", "+y+x+z", "x+y+z+", "*x+y+z", "+x+y+z+"] {
            assert_eq!(corner_index(bad), None, "{bad:?}");
        }
    }
}
