//! Bots: clients that play by themselves. [`behaviour`] decides the inputs;
//! the `bot` and `load` commands of the binary run many of them.

pub mod behaviour;

pub use behaviour::{Behaviour, Brain};
