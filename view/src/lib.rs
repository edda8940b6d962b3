//! Quiver's viewer: a page that draws the world in 3D (three.js, embedded)
//! and the pieces that feed it, live or from a recording. The server's live
//! feed (`/live`) and the `view` command are built from these.
//!
//! - [`scene`]: the [`ViewScene`], what the page draws, described once (JSON);
//! - [`frame`]: one frame of what moved, in a fixed little-endian layout the
//!   page reads with a `DataView`;
//! - [`recording`]: offline runs (`.qrec`, simulate's CSV) as a [`Recording`];
//! - [`replay`]: the routes that serve a recording to the page;
//! - [`assets`]: the page, its scripts and the vendored three.js;
//! - [`browser`]: headless Chromium, for screenshots.
//!
//! Nothing here knows the server's core: the server hands in its world and
//! its snapshot captures, so the page shows exactly what players are sent.

pub mod assets;
pub mod browser;
pub mod frame;
pub mod recording;
pub mod replay;
pub mod scene;

pub use recording::{Recording, RecordingError};
pub use replay::Replay;
pub use scene::ViewScene;
