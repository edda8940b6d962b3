//! Snapshots: the world's quantised state ([`state`], [`quantize`]) and the
//! bit-packed encoding that carries it ([`codec`], one entity's bits in
//! [`fields`], parts packed from planned entities in [`plan`], on the bit
//! writer and reader of [`bits`]). The datagram that
//! frames a snapshot part is in [`crate::datagram`].
//!
//! The bit writer is ours rather than a crate's: the codec needs a counting
//! sink with the writer's exact arithmetic, copies of bit ranges (a state is
//! written once and copied into every part and client that carries it) and
//! reads that refuse bad bits instead of panicking, on a hot path where
//! every snapshot of every client goes through it.

pub mod bits;
pub mod codec;
pub mod fields;
pub mod plan;
pub mod quantize;
pub mod state;

pub use state::{BodyState, ParticleState, SnapshotBody};
