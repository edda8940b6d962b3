//! Serving a [`Recording`] to the page: `/view.json` says "replay",
//! `/replay/scene.json` is the [`ViewScene`] of the scene it ran,
//! `/replay/frames.bin` every frame (each after its u32 length). The page
//! holds them all, so play, pause, speed and the slider need no server.

use std::sync::Arc;

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use bytes::Bytes;
use quiver_physics::World;

use crate::assets;
use crate::frame;
use crate::recording::Recording;
use crate::scene::ViewScene;

/// A recording ready to serve.
#[derive(Clone, Debug)]
pub struct Replay {
    scene_json: Arc<String>,
    frames: Bytes,
    /// The time of the last frame (s).
    pub duration: f64,
    pub frame_count: usize,
}

impl Replay {
    /// `recording` of the scene `world` was built from (before any step).
    pub fn new(recording: &Recording, world: &World) -> Self {
        let mut scene = ViewScene::of(world, &recording.scene_name, 0..0);
        scene.include(
            recording
                .frames
                .iter()
                .flat_map(|f| f.state.particles.iter().map(|p| p.position)),
        );
        let mut frames = Vec::new();
        for (i, f) in recording.frames.iter().enumerate() {
            let bytes = frame::encode(i as u32, f.step, f.time, &f.state);
            frames.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
            frames.extend_from_slice(&bytes);
        }
        Self {
            scene_json: Arc::new(scene.to_json()),
            frames: Bytes::from(frames),
            duration: recording.frames.last().map_or(0.0, |f| f.time),
            frame_count: recording.frames.len(),
        }
    }

    /// The page, its assets and this recording.
    pub fn router(&self) -> Router {
        let scene = Arc::clone(&self.scene_json);
        let frames = self.frames.clone();
        Router::new()
            .merge(assets::routes())
            .merge(assets::mode_route("replay"))
            .route(
                "/replay/scene.json",
                get(move || {
                    let scene = Arc::clone(&scene);
                    async move {
                        (
                            [(header::CONTENT_TYPE, "application/json")],
                            scene.to_string(),
                        )
                            .into_response()
                    }
                }),
            )
            .route(
                "/replay/frames.bin",
                get(move || {
                    let frames = frames.clone();
                    async move {
                        ([(header::CONTENT_TYPE, "application/octet-stream")], frames)
                            .into_response()
                    }
                }),
            )
    }
}
