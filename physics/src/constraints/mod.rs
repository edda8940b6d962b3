//! Positional constraints: one typed array per kind, each projected by the
//! mass-weighted minimal displacement of its particles.
//!
//! | kind | file | constraint |
//! |---|---|---|
//! | distance, min_distance, max_distance | `pair.rs` | `|a-b| = d`, `>= d`, `<= d` |
//! | angle | `angle.rs` | angle at `b` of `(a,b,c)` in `[min, max]` |
//! | coplanar, collinear | `point_set.rs` | N particles on one plane / one line |
//! | volume | `volume.rs` | closed mesh keeps its volume (seed: uniform scale) |
//! | pin | `pin.rs` | particle at a (movable) target |
//! | plane | `plane.rs` | particle in a half-space `(p-q)·n >= r` |
//! | contact, static_contact, body_contact | `contact/` | made each substep by the narrow phase (`collision/`) |
//!
//! A world holds only the kinds its scene uses ([`ConstraintStore`] keeps an
//! `Option` per kind) and a step visits only those present: `plan.rs` lists
//! them once per solve, for every iteration of it.

pub mod angle;
pub mod coloring;
pub mod contact;
pub mod pair;
pub mod pin;
mod plan;
pub mod plane;
pub mod point_set;
pub mod volume;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::particles::Particles;
use crate::settings::ConstraintOrder;

pub use angle::{AngleConstraint, AngleSet};
pub use contact::{BodyContactSet, ContactSet, StaticContactSet};
pub use pair::{AtLeast, AtMost, PairConstraint, PairRule, PairSet, Rod};
pub use pin::{Pin, PinId, PinSet};
pub use plane::{HalfSpace, PlaneId, PlaneSet};
pub use point_set::{Collinear, Coplanar, PointSetKind, PointSetSet};
pub use volume::{VolumeConstraint, VolumeSet};

pub(crate) use plan::SweepPlan;

/// The kinds of constraint a scene can name, in the order an iteration solves
/// them (the store's order, [`store_kinds`], without the contacts the
/// collision stage makes).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    strum::EnumIter,
    strum::IntoStaticStr,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum ConstraintKind {
    Distance,
    MinDistance,
    MaxDistance,
    Angle,
    Coplanar,
    Collinear,
    Volume,
    Pin,
    Plane,
}

impl ConstraintKind {
    /// Every kind, in solve order.
    pub fn all() -> impl Iterator<Item = ConstraintKind> {
        <Self as strum::IntoEnumIterator>::iter()
    }

    /// The name used in scene files.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// A handle to a constraint: its kind and its insertion index within that kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ConstraintId {
    pub kind: ConstraintKind,
    pub index: u32,
}

/// What every constraint kind provides to the solver. Implementations keep their
/// hot loop monomorphic; the solver dispatches once per kind per iteration.
///
/// Violations are in metres for every kind (the largest displacement the
/// projection would apply), so one tolerance serves them all.
pub trait ConstraintSet: std::fmt::Debug + Send + Sync {
    /// The kind's name: a scene-file constraint kind, or `contact` /
    /// `static_contact` for the sets the collision stage makes.
    fn name(&self) -> &'static str;
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Rebuilds the solve order (colouring) after constraints, particles or
    /// masses changed.
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder);
    /// Calls `join(a, b)` for pairs of particles this set couples, enough to
    /// connect all the particles of each of its constraints (a chain through
    /// them will do): particles coupled this way rest, sleep and wake as one
    /// island (`crate::sleep`). A kind whose constraints each move one
    /// particle (pins, half-spaces, static contacts) couples nothing.
    fn couple(&self, join: &mut dyn FnMut(u32, u32));
    /// One Gauss-Seidel sweep in solve order; returns the largest violation met.
    fn project_all(&mut self, particles: &mut Particles) -> f64;
    /// The same sweep, measuring nothing: the iterations of a tolerance-0
    /// solve before its last, which nothing asks for a violation. A kind may
    /// skip its bookkeeping here.
    fn project_all_unmeasured(&mut self, particles: &mut Particles) {
        self.project_all(particles);
    }
    /// Projects constraint `index` (in solve order) alone; returns its violation before.
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64;
    /// The violation of constraint `index` (in solve order), in metres.
    fn violation(&self, index: usize, particles: &Particles) -> f64;
    fn max_violation(&self, particles: &Particles) -> f64 {
        (0..self.len())
            .map(|i| self.violation(i, particles))
            .fold(0.0, f64::max)
    }
    /// True when each constraint moves one particle only (pins, half-spaces): the
    /// Jacobi solver projects these in place after the joint update.
    fn is_local(&self) -> bool {
        false
    }
    /// Jacobi layout: pushes each constraint's correction slots (the particle
    /// of each), constraint by constraint in solve order. Local kinds have none.
    fn jacobi_slots(&self, _out: &mut JacobiSlots) {}
    /// Jacobi: writes every slot's displacement, all computed from the same
    /// positions, each constraint's mass-weighted (equal and opposite);
    /// returns the largest violation met. Local kinds have none.
    fn jacobi_corrections(&self, _particles: &Particles, _out: &mut [DVec3]) -> f64 {
        0.0
    }
}

/// The Jacobi solver's slots: one per particle a constraint moves, and where
/// each constraint's slots end, so its corrections can be scaled together
/// (`step/jacobi.rs`).
#[derive(Debug, Default)]
pub struct JacobiSlots {
    pub(crate) particles: Vec<u32>,
    pub(crate) ends: Vec<u32>,
}

impl JacobiSlots {
    /// Appends one constraint's slots, in the order it writes its corrections.
    pub fn push(&mut self, particles: impl IntoIterator<Item = u32>) {
        self.particles.extend(particles);
        self.ends.push(self.particles.len() as u32);
    }
}

/// Couples `members` as a chain, each to the next: [`ConstraintSet::couple`]
/// for a constraint over many particles.
pub(crate) fn couple_chain(members: &[u32], join: &mut dyn FnMut(u32, u32)) {
    members.windows(2).for_each(|w| join(w[0], w[1]));
}

/// What a sweep keeps of the violations it meets, one `add` per constraint.
/// A NaN violation is skipped, as `f64::max` would.
pub(crate) trait Tally: Default {
    fn add(&mut self, violation: f64);
    /// Sweeps a whole set into the tally.
    #[inline(always)]
    fn sweep(&mut self, set: &mut impl ConstraintSet, particles: &mut Particles) {
        self.add(set.project_all(particles));
    }
}

/// The largest violation (at least 0): for the tolerance test and the report.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Largest(pub f64);

impl Tally for Largest {
    #[inline(always)]
    fn add(&mut self, violation: f64) {
        if violation > self.0 {
            self.0 = violation;
        }
    }
}

/// Keeps nothing: the projections alone, as a loop stripped to them.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Untallied;

impl Tally for Untallied {
    #[inline(always)]
    fn add(&mut self, _violation: f64) {}
    #[inline(always)]
    fn sweep(&mut self, set: &mut impl ConstraintSet, particles: &mut Particles) {
        set.project_all_unmeasured(particles);
    }
}

/// One constraint's violation, as it was added.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Violation(pub f64);

impl Tally for Violation {
    #[inline(always)]
    fn add(&mut self, violation: f64) {
        self.0 = violation;
    }
}

/// Every kind a [`ConstraintStore`] holds, in solve order: the one list the
/// store, its iterators and the sweep plan (`plan.rs`) are made from. The pair
/// kinds come first (the plan sweeps them as bare loops); then shape
/// constraints, this substep's contacts, pins, and half-spaces last, so the
/// last word in every iteration belongs to "do not go through the floor".
macro_rules! store_kinds {
    ($then:ident) => {
        $then! {
            pairs {
                distance: Rod,
                min_distance: AtLeast,
                max_distance: AtMost,
            }
            others {
                angle: Angle(AngleSet),
                coplanar: Coplanar(PointSetSet<Coplanar>),
                collinear: Collinear(PointSetSet<Collinear>),
                volume: Volume(VolumeSet),
                contact: Contact(ContactSet),
                body_contact: BodyContact(BodyContactSet),
                static_contact: StaticContact(StaticContactSet),
                pin: Pin(PinSet),
                plane: Plane(PlaneSet),
            }
        }
    };
}
pub(crate) use store_kinds;

macro_rules! define_store {
    (
        pairs { $($pair:ident: $rule:ty,)* }
        others { $($other:ident: $variant:ident($set:ty),)* }
    ) => {
        /// The constraints of one world: an `Option` per kind, present only when used.
        #[derive(Debug, Default)]
        pub struct ConstraintStore {
            $(pub $pair: Option<PairSet<$rule>>,)*
            $(pub $other: Option<$set>,)*
        }

        impl ConstraintStore {
            /// The kinds present, in solve order.
            pub fn sets(&self) -> impl Iterator<Item = &dyn ConstraintSet> {
                [
                    $(self.$pair.as_ref().map(|s| s as &dyn ConstraintSet),)*
                    $(self.$other.as_ref().map(|s| s as &dyn ConstraintSet),)*
                ]
                .into_iter()
                .flatten()
            }

            pub fn sets_mut(&mut self) -> impl Iterator<Item = &mut dyn ConstraintSet> {
                [
                    $(self.$pair.as_mut().map(|s| s as &mut dyn ConstraintSet),)*
                    $(self.$other.as_mut().map(|s| s as &mut dyn ConstraintSet),)*
                ]
                .into_iter()
                .flatten()
            }
        }
    };
}

store_kinds!(define_store);

/// What a store holds, as far as a solve can skip planning its sweeps.
#[derive(Debug)]
pub(crate) enum Lone<'a> {
    /// No constraint at all.
    Nothing,
    /// Static contacts and nothing else (a lone particle against the level:
    /// a bot's prediction).
    Statics(&'a mut StaticContactSet),
    /// Anything else.
    More,
}

impl ConstraintStore {
    /// Whether the store is empty or holds static contacts alone: found
    /// with a test of each kind, without planning a sweep.
    pub(crate) fn lone(&mut self) -> Lone<'_> {
        fn absent(set: Option<&impl ConstraintSet>) -> bool {
            set.is_none_or(|s| s.is_empty())
        }
        // Every kind by name, so that a new one cannot be forgotten here.
        let ConstraintStore {
            distance,
            min_distance,
            max_distance,
            angle,
            coplanar,
            collinear,
            volume,
            contact,
            body_contact,
            static_contact,
            pin,
            plane,
        } = self;
        let others_absent = absent(distance.as_ref())
            && absent(min_distance.as_ref())
            && absent(max_distance.as_ref())
            && absent(angle.as_ref())
            && absent(coplanar.as_ref())
            && absent(collinear.as_ref())
            && absent(volume.as_ref())
            && absent(contact.as_ref())
            && absent(body_contact.as_ref())
            && absent(pin.as_ref())
            && absent(plane.as_ref());
        match static_contact {
            _ if !others_absent => Lone::More,
            Some(statics) if !statics.is_empty() => Lone::Statics(statics),
            _ => Lone::Nothing,
        }
    }

    /// Runs `f` with the sweeps of one Gauss-Seidel iteration over the
    /// non-empty kinds, in solve order (`plan.rs`): planned once, for every
    /// iteration of a solve.
    #[inline(always)]
    pub(crate) fn with_plan<T>(&mut self, f: impl FnOnce(&mut SweepPlan<'_>) -> T) -> T {
        f(&mut SweepPlan::of(self))
    }

    /// One Gauss-Seidel sweep over every kind present, in solve order; returns
    /// the largest violation met.
    pub fn project_all(&mut self, particles: &mut Particles) -> f64 {
        self.with_plan(|plan| plan.sweep(particles))
    }

    /// Total number of constraints of every kind.
    pub fn len(&self) -> usize {
        self.sets().map(|s| s.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The names of the kinds present, in solve order.
    pub fn kinds(&self) -> Vec<&'static str> {
        self.sets().map(|s| s.name()).collect()
    }

    /// Largest violation over every constraint, measured now (metres).
    pub fn max_violation(&self, particles: &Particles) -> f64 {
        self.sets()
            .map(|s| s.max_violation(particles))
            .fold(0.0, f64::max)
    }
}
