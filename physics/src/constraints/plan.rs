//! The sweeps of one Gauss-Seidel iteration, planned once per solve.
//!
//! A [`SweepPlan`] is made when a solve starts (after the collision stage made
//! the substep's contacts) and serves every iteration of it, so an iteration
//! pays only for the kinds a scene has, not a test of all twelve:
//!
//! - the three pair kinds, first in solve order, each as its bare solve order
//!   when it is swept one by one (no batch large enough for lanes), its loop
//!   inlined into the iteration. An absent pair kind is an empty solve order;
//! - the other kinds present (non-empty), listed in solve order by their
//!   concrete type, each through its own sweep (a direct call).
//!
//! When the pair kinds swept one by one are all a store has (ropes, chains,
//! trusses), a tolerance-0 solve is one out-of-line function looping over
//! iterations and the loops of the pair kinds present ([`PairsInOrder::cascade`],
//! one such function per combination of kinds): the shape of a solver written
//! by hand for the scene. PERF: out of line and made for the kinds present,
//! the loops get the registers to themselves; an absent kind's empty loop
//! would hold a register the rope loop needs.

use glam::DVec3;

use super::pair::{self, AtLeast, AtMost, PairConstraint, PairRule, PairSet, Rod};
use super::{
    AngleSet, BodyContactSet, Collinear, ConstraintSet, ConstraintStore, ContactSet, Coplanar,
    Largest, PinSet, PlaneSet, PointSetSet, StaticContactSet, Tally, Untallied, VolumeSet,
    store_kinds,
};
use crate::particles::Particles;

/// How a pair kind is swept.
#[derive(Debug)]
enum PairSweep<'a, R> {
    /// One by one in this solve order (empty when the kind is absent).
    InOrder(&'a [PairConstraint]),
    /// Batch by batch, the large independent ones in lanes.
    Batched(&'a PairSet<R>),
}

impl<'a, R: PairRule> PairSweep<'a, R> {
    #[inline(always)]
    fn of(set: Option<&'a PairSet<R>>) -> Self {
        match set {
            None => PairSweep::InOrder(&[]),
            Some(set) if set.sweeps_one_by_one() => PairSweep::InOrder(set.solve_order()),
            Some(set) => PairSweep::Batched(set),
        }
    }

    fn is_empty(&self) -> bool {
        match self {
            PairSweep::InOrder(constraints) => constraints.is_empty(),
            PairSweep::Batched(set) => set.is_empty(),
        }
    }

    #[inline(always)]
    fn run<T: Tally>(&self, pos: &mut [DVec3], inv_mass: &[f64], tally: T) -> T {
        match self {
            PairSweep::InOrder(constraints) => {
                pair::project_in_order::<R, T>(constraints, pos, inv_mass, tally)
            }
            PairSweep::Batched(set) => set.sweep_batched::<T>(pos, inv_mass, tally),
        }
    }
}

/// The solve orders of the three pair kinds (each empty when absent), when
/// they are all a plan has and each is swept one by one.
#[derive(Clone, Copy, Debug)]
struct PairsInOrder<'a> {
    rods: InOrder<'a, Rod>,
    at_least: InOrder<'a, AtLeast>,
    at_most: InOrder<'a, AtMost>,
}

impl PairsInOrder<'_> {
    /// `iterations` sweeps (at least one), measuring only the last; returns
    /// its largest violation. The loop is made for the kinds present only
    /// (a rope bridge's rods and ropes: two slices, not three), so it holds
    /// no more in registers than a hand-written one would.
    fn cascade(&self, pos: &mut [DVec3], inv_mass: &[f64], iterations: u32) -> f64 {
        let PairsInOrder {
            rods,
            at_least,
            at_most,
        } = *self;
        let present = (!rods.is_empty(), !at_least.is_empty(), !at_most.is_empty());
        match present {
            (true, false, false) => cascade(rods, pos, inv_mass, iterations),
            (false, true, false) => cascade(at_least, pos, inv_mass, iterations),
            (false, false, true) => cascade(at_most, pos, inv_mass, iterations),
            (true, true, false) => cascade((rods, at_least), pos, inv_mass, iterations),
            (true, false, true) => cascade((rods, at_most), pos, inv_mass, iterations),
            (false, true, true) => cascade((at_least, at_most), pos, inv_mass, iterations),
            (true, true, true) => cascade((rods, (at_least, at_most)), pos, inv_mass, iterations),
            (false, false, false) => 0.0,
        }
    }
}

/// One pair kind's solve order, with its rule.
#[derive(Debug)]
struct InOrder<'a, R> {
    constraints: &'a [PairConstraint],
    rule: std::marker::PhantomData<R>,
}

impl<R> Clone for InOrder<'_, R> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<R> Copy for InOrder<'_, R> {}

impl<'a, R> InOrder<'a, R> {
    fn new(constraints: &'a [PairConstraint]) -> Self {
        Self {
            constraints,
            rule: std::marker::PhantomData,
        }
    }

    fn is_empty(&self) -> bool {
        self.constraints.is_empty()
    }
}

/// Pair kinds swept one after another: one kind, or a pair of sweeps.
trait InOrderSweep: Copy {
    fn sweep<T: Tally>(&self, pos: &mut [DVec3], inv_mass: &[f64], tally: T) -> T;
}

impl<R: PairRule> InOrderSweep for InOrder<'_, R> {
    #[inline(always)]
    fn sweep<T: Tally>(&self, pos: &mut [DVec3], inv_mass: &[f64], tally: T) -> T {
        pair::project_in_order::<R, T>(self.constraints, pos, inv_mass, tally)
    }
}

impl<A: InOrderSweep, B: InOrderSweep> InOrderSweep for (A, B) {
    #[inline(always)]
    fn sweep<T: Tally>(&self, pos: &mut [DVec3], inv_mass: &[f64], tally: T) -> T {
        let tally = self.0.sweep(pos, inv_mass, tally);
        self.1.sweep(pos, inv_mass, tally)
    }
}

/// `iterations` sweeps of `kinds` (at least one), measuring only the last.
/// Out of line: see the module's notes.
#[inline(never)]
fn cascade<S: InOrderSweep>(kinds: S, pos: &mut [DVec3], inv_mass: &[f64], iterations: u32) -> f64 {
    let inv_mass = same_length(pos, inv_mass);
    for _ in 1..iterations {
        kinds.sweep(pos, inv_mass, Untallied);
    }
    kinds.sweep(pos, inv_mass, Largest::default()).0
}

/// `inv_mass` cut to the length of `pos` (they are one particle array each, so
/// equal): the compiler then knows one bounds check covers a particle's
/// position and mass, and a pair projection checks each end once, not twice.
#[inline(always)]
fn same_length<'m>(pos: &[DVec3], inv_mass: &'m [f64]) -> &'m [f64] {
    &inv_mass[..pos.len()]
}

macro_rules! define_plan {
    (
        pairs { $($pair:ident: $rule:ty,)* }
        others { $($other:ident: $variant:ident($set:ty),)* }
    ) => {
        /// How many kinds other than the pair kinds a store can hold.
        const OTHER_KINDS: usize = [$(stringify!($other)),*].len();

        /// A set other than the pair kinds, by its concrete type, so its sweep
        /// is a direct call.
        #[derive(Debug)]
        enum OtherSet<'a> {
            $($variant(&'a mut $set),)*
        }

        impl OtherSet<'_> {
            #[inline(always)]
            fn sweep<T: Tally>(&mut self, particles: &mut Particles, tally: &mut T) {
                match self {
                    $(OtherSet::$variant(set) => tally.sweep(*set, particles),)*
                }
            }
        }

        /// The sweeps of one iteration over a store's kinds, in solve order.
        #[derive(Debug)]
        pub(crate) struct SweepPlan<'a> {
            $($pair: PairSweep<'a, $rule>,)*
            /// The other non-empty sets, in solve order: `others[..others_len]`.
            others: [Option<OtherSet<'a>>; OTHER_KINDS],
            others_len: usize,
        }

        impl<'a> SweepPlan<'a> {
            /// Plans the sweeps of `store`. Out of line, so the plan (a couple
            /// of hundred bytes) is written in place rather than built and
            /// copied twice a solve.
            #[inline(never)]
            pub(crate) fn of(store: &'a mut ConstraintStore) -> SweepPlan<'a> {
                let ConstraintStore { $($pair,)* $($other,)* } = store;
                let mut plan = SweepPlan {
                    $($pair: PairSweep::of($pair.as_ref()),)*
                    others: [const { None }; OTHER_KINDS],
                    others_len: 0,
                };
                $(plan.other($other.as_mut(), OtherSet::$variant);)*
                plan
            }
        }
    };
}

store_kinds!(define_plan);

impl<'a> SweepPlan<'a> {
    /// Lists `set` when it is present and not empty.
    #[inline(always)]
    fn other<S: ConstraintSet>(
        &mut self,
        set: Option<&'a mut S>,
        other: fn(&'a mut S) -> OtherSet<'a>,
    ) {
        let Some(set) = set.filter(|s| !s.is_empty()) else {
            return;
        };
        if let Some(slot) = self.others.get_mut(self.others_len) {
            *slot = Some(other(set));
            self.others_len += 1;
        }
    }

    /// No constraint at all.
    pub(crate) fn is_empty(&self) -> bool {
        self.distance.is_empty()
            && self.min_distance.is_empty()
            && self.max_distance.is_empty()
            && self.others_len == 0
    }

    /// `iterations` sweeps (at least one), measuring only the last: the
    /// violations of the ones before it are asked for by nothing. Returns the
    /// last one's largest violation.
    pub(crate) fn cascade(&mut self, particles: &mut Particles, iterations: u32) -> f64 {
        if let Some(pairs) = self.pairs_in_order() {
            return pairs.cascade(&mut particles.position, &particles.inv_mass, iterations);
        }
        for _ in 1..iterations {
            self.sweep_unmeasured(particles);
        }
        self.sweep(particles)
    }

    /// The pair kinds' solve orders, when they are all the plan has and each
    /// is swept one by one.
    fn pairs_in_order(&self) -> Option<PairsInOrder<'a>> {
        match (&self.distance, &self.min_distance, &self.max_distance) {
            (
                PairSweep::InOrder(rods),
                PairSweep::InOrder(at_least),
                PairSweep::InOrder(at_most),
            ) if self.others_len == 0 => Some(PairsInOrder {
                rods: InOrder::new(rods),
                at_least: InOrder::new(at_least),
                at_most: InOrder::new(at_most),
            }),
            _ => None,
        }
    }

    /// One sweep; returns the largest violation met.
    #[inline]
    pub(crate) fn sweep(&mut self, particles: &mut Particles) -> f64 {
        self.run::<Largest>(particles).0
    }

    /// One sweep measuring nothing: the projections alone.
    #[inline]
    pub(crate) fn sweep_unmeasured(&mut self, particles: &mut Particles) {
        self.run::<Untallied>(particles);
    }

    #[inline(always)]
    fn run<T: Tally>(&mut self, particles: &mut Particles) -> T {
        let pos = &mut particles.position[..];
        let inv_mass = same_length(pos, &particles.inv_mass);
        let mut tally = T::default();
        tally = self.distance.run(pos, inv_mass, tally);
        tally = self.min_distance.run(pos, inv_mass, tally);
        tally = self.max_distance.run(pos, inv_mass, tally);
        for set in self.others[..self.others_len].iter_mut().flatten() {
            set.sweep(particles, &mut tally);
        }
        tally
    }
}
