//! What a bot wants each frame: wander, chase the nearest player, stand idle,
//! or wander while jumping. Seeded, so a run repeats.

use std::str::FromStr;
use std::time::Duration;

use quiver_physics::DVec3;
use quiver_physics::rng::SplitMix64;

use crate::core::{ClientCore, Controls};

/// How far from the origin a wanderer strays before it turns back (m).
pub const WANDER_RADIUS: f64 = 15.0;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Behaviour {
    #[default]
    Wander,
    Chase,
    Idle,
    Jump,
}

impl FromStr for Behaviour {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "wander" => Ok(Self::Wander),
            "chase" => Ok(Self::Chase),
            "idle" => Ok(Self::Idle),
            "jump" => Ok(Self::Jump),
            other => Err(format!(
                "unknown behaviour `{other}` (expected wander, chase, idle or jump)"
            )),
        }
    }
}

impl std::fmt::Display for Behaviour {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Wander => "wander",
            Self::Chase => "chase",
            Self::Idle => "idle",
            Self::Jump => "jump",
        })
    }
}

/// One bot's decision state.
#[derive(Clone, Debug)]
pub struct Brain {
    behaviour: Behaviour,
    rng: SplitMix64,
    heading: DVec3,
    next_turn: Duration,
    next_jump: Duration,
    jump_until: Duration,
}

impl Brain {
    pub fn new(behaviour: Behaviour, seed: u64) -> Self {
        Self {
            behaviour,
            rng: SplitMix64::new(seed),
            heading: DVec3::X,
            next_turn: Duration::ZERO,
            next_jump: Duration::ZERO,
            jump_until: Duration::ZERO,
        }
    }

    pub fn behaviour(&self) -> Behaviour {
        self.behaviour
    }

    /// This frame's controls for the client's avatar as it is shown at `now`.
    pub fn controls(&mut self, now: Duration, client: &ClientCore) -> Controls {
        let here = client.avatar_view(now).map(|a| a.position);
        let movement = match self.behaviour {
            Behaviour::Idle => DVec3::ZERO,
            Behaviour::Wander | Behaviour::Jump => self.wander(now, here),
            Behaviour::Chase => match (here, nearest(client, here)) {
                (Some(here), Some(target)) => flat(target - here),
                _ => self.wander(now, here),
            },
        };
        let mut jump = false;
        if self.behaviour == Behaviour::Jump {
            if now >= self.next_jump {
                self.jump_until = now + Duration::from_millis(100);
                self.next_jump = now + Duration::from_secs_f64(self.rng.range(0.8, 1.6));
            }
            jump = now < self.jump_until;
        }
        Controls {
            movement: [movement.x as f32, 0.0, movement.z as f32],
            jump,
            grab: false,
        }
    }

    fn wander(&mut self, now: Duration, here: Option<DVec3>) -> DVec3 {
        if now >= self.next_turn {
            let angle = self.rng.range(0.0, std::f64::consts::TAU);
            self.heading = DVec3::new(angle.cos(), 0.0, angle.sin());
            self.next_turn = now + Duration::from_secs_f64(self.rng.range(1.0, 3.0));
        }
        if let Some(here) = here {
            let out = DVec3::new(here.x, 0.0, here.z);
            if out.length() > WANDER_RADIUS && self.heading.dot(out) > 0.0 {
                self.heading = flat(-out);
            }
        }
        self.heading
    }
}

/// The nearest other player in the newest snapshot.
fn nearest(client: &ClientCore, here: Option<DVec3>) -> Option<DVec3> {
    let here = here?;
    client
        .other_avatars()
        .into_iter()
        .map(|(_, p)| p)
        .min_by(|a, b| {
            (*a - here)
                .length_squared()
                .total_cmp(&(*b - here).length_squared())
        })
}

/// The horizontal unit direction of `v` (zero when it has none).
fn flat(v: DVec3) -> DVec3 {
    let v = DVec3::new(v.x, 0.0, v.z);
    if v.length() > 1e-9 {
        v / v.length()
    } else {
        DVec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn behaviours_parse_and_print() {
        for b in [
            Behaviour::Wander,
            Behaviour::Chase,
            Behaviour::Idle,
            Behaviour::Jump,
        ] {
            assert_eq!(b.to_string().parse::<Behaviour>(), Ok(b));
        }
        let err = "fly".parse::<Behaviour>().expect_err("unknown");
        assert!(err.contains("fly"), "{err}");
    }

    #[test]
    fn a_wanderer_turns_now_and_then_and_the_same_seed_repeats() {
        let client = ClientCore::new(Duration::ZERO, "bot", None);
        let mut a = Brain::new(Behaviour::Wander, 9);
        let mut b = Brain::new(Behaviour::Wander, 9);
        let mut headings = Vec::new();
        for frame in 0..600u64 {
            let now = Duration::from_millis(frame * 16);
            let ca = a.controls(now, &client);
            assert_eq!(ca, b.controls(now, &client));
            let m = ca.movement;
            let length = (m[0] * m[0] + m[2] * m[2]).sqrt();
            assert!((length - 1.0).abs() < 1e-5);
            if headings.last() != Some(&m) {
                headings.push(m);
            }
        }
        // ~9.6 s at one turn per 1-3 s.
        assert!(
            (3..=10).contains(&headings.len()),
            "{} headings",
            headings.len()
        );
    }
}
