//! The page and its scripts, embedded in the binary (`include_bytes!`), so
//! that the viewer works offline and no build or test fetches anything.
//! three.js comes as one vendored bundle (`web/vendor/`, rebuilt by its
//! `build.sh` from pinned npm versions) with its licence.

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;

/// (path, content type, bytes) of every file the page loads.
pub const ASSETS: &[(&str, &str, &[u8])] = &[
    ("/", HTML, include_bytes!("../web/index.html")),
    ("/viewer.css", CSS, include_bytes!("../web/viewer.css")),
    ("/js/main.js", JS, include_bytes!("../web/js/main.js")),
    ("/js/view.js", JS, include_bytes!("../web/js/view.js")),
    ("/js/meshes.js", JS, include_bytes!("../web/js/meshes.js")),
    ("/js/world.js", JS, include_bytes!("../web/js/world.js")),
    ("/js/frames.js", JS, include_bytes!("../web/js/frames.js")),
    ("/js/overlay.js", JS, include_bytes!("../web/js/overlay.js")),
    ("/js/replay.js", JS, include_bytes!("../web/js/replay.js")),
    ("/js/live.js", JS, include_bytes!("../web/js/live.js")),
    (
        "/vendor/three.bundle.js",
        JS,
        include_bytes!("../web/vendor/three.bundle.js"),
    ),
    (
        "/vendor/LICENSE-three",
        TEXT,
        include_bytes!("../web/vendor/LICENSE-three"),
    ),
];

const HTML: &str = "text/html; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const TEXT: &str = "text/plain; charset=utf-8";

/// The routes serving [`ASSETS`], for any router state.
pub fn routes<S: Clone + Send + Sync + 'static>() -> Router<S> {
    ASSETS
        .iter()
        .fold(Router::new(), |router, &(path, content_type, bytes)| {
            router.route(
                path,
                get(move || async move {
                    ([(header::CONTENT_TYPE, content_type)], bytes).into_response()
                }),
            )
        })
}

/// `/view.json`: what the page is to show, `{"mode":"live"}` or `{"mode":"replay"}`.
pub fn mode_route<S: Clone + Send + Sync + 'static>(mode: &'static str) -> Router<S> {
    let body = format!("{{\"mode\":\"{mode}\"}}");
    Router::new().route(
        "/view.json",
        get(move || async move { ([(header::CONTENT_TYPE, "application/json")], body).into_response() }),
    )
}
