//! The HTTP endpoint's token (`--http-token-file`), as a program and as a
//! browser can give it.
//!
//! A program (Prometheus, curl) sends `Authorization: Bearer TOKEN` on every
//! request. A browser cannot add a header to a page it opens or to the
//! page's WebSocket, so the viewer's address carries the token once:
//! `/?token=TOKEN` is answered with a redirect to the same address without
//! it (so it leaves the address bar and the history) and a cookie that every
//! later request of the page sends by itself (its script, `/view.json`, the
//! `/live` WebSocket).
//!
//! The cookie is `HttpOnly` (the page's script cannot read it, so a script
//! injected into the page cannot carry it off) and `SameSite=Strict` (another
//! site's page cannot make the browser send it, so it cannot open `/live`
//! as the operator). It holds a SHA-256 of the token, not the token: what a
//! browser's cookie store keeps does not give away the token that other
//! programs use. Without TLS the token and the cookie cross the network as
//! plain text, as the bearer header does; run the endpoint behind a
//! TLS-terminating proxy when it is not on loopback.
//!
//! Nothing here logs a request, its query or its headers.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};

use crate::core::constant_time_eq;

/// The cookie's name.
const COOKIE: &str = "quiver_token";

/// The token and the cookie value that stands for it.
#[derive(Debug)]
pub(super) struct HttpToken {
    token: String,
    cookie: String,
}

impl HttpToken {
    pub(super) fn new(token: String) -> Self {
        let cookie = hex::encode(Sha256::digest(token.as_bytes()));
        Self { token, cookie }
    }

    fn is_token(&self, given: &str) -> bool {
        constant_time_eq(given.as_bytes(), self.token.as_bytes())
    }

    fn is_cookie(&self, given: &str) -> bool {
        constant_time_eq(given.as_bytes(), self.cookie.as_bytes())
    }

    /// Whether `request` carries the token as a bearer header or the cookie.
    fn admits(&self, request: &Request) -> bool {
        let headers = request.headers();
        let bearer = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if bearer.is_some_and(|given| self.is_token(given)) {
            return true;
        }
        headers
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .filter_map(|pair| pair.trim().strip_prefix(COOKIE)?.strip_prefix('='))
            .any(|given| self.is_cookie(given))
    }

    /// `/?token=TOKEN` with the right token: the redirect that sets the
    /// cookie, to `/` with the rest of the query.
    fn exchange(&self, request: &Request) -> Option<Response> {
        if request.uri().path() != "/" {
            return None;
        }
        let query = request.uri().query()?;
        let given = form_urlencoded::parse(query.as_bytes()).find(|(k, _)| k == "token")?;
        if !self.is_token(&given.1) {
            return None;
        }
        let rest: Vec<&str> = query
            .split('&')
            .filter(|pair| pair.split('=').next() != Some("token"))
            .collect();
        let location = if rest.is_empty() {
            "/".to_string()
        } else {
            format!("/?{}", rest.join("&"))
        };
        let cookie = format!(
            "{COOKIE}={}; HttpOnly; SameSite=Strict; Path=/",
            self.cookie
        );
        let (Ok(location), Ok(cookie)) = (
            HeaderValue::from_str(&location),
            HeaderValue::from_str(&cookie),
        ) else {
            return None;
        };
        Some(
            (
                StatusCode::SEE_OTHER,
                [(header::LOCATION, location), (header::SET_COOKIE, cookie)],
            )
                .into_response(),
        )
    }
}

/// Lets through requests that carry the token (header or cookie), trades a
/// right `/?token=` for the cookie, and refuses the rest.
pub(super) async fn require(
    State(token): State<Arc<HttpToken>>,
    request: Request,
    next: Next,
) -> Response {
    if token.admits(&request) {
        return next.run(request).await;
    }
    if let Some(redirect) = token.exchange(&request) {
        return redirect;
    }
    (
        StatusCode::UNAUTHORIZED,
        [(header::WWW_AUTHENTICATE, "Bearer")],
        "this endpoint needs Authorization: Bearer TOKEN (--http-token-file); \
         a browser opens /?token=TOKEN once\n",
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;

    fn request(uri: &str, headers: &[(header::HeaderName, &str)]) -> Request {
        let mut builder = Request::builder().uri(uri);
        for (name, value) in headers {
            builder = builder.header(name, *value);
        }
        builder.body(Body::empty()).expect("a valid request")
    }

    #[test]
    fn the_header_or_the_cookie_admits_and_nothing_else_does() {
        let token = HttpToken::new("0123456789abcdef0123".into());
        let cookie = format!("a=1; {COOKIE}={}", token.cookie);
        assert!(token.admits(&request(
            "/metrics",
            &[(header::AUTHORIZATION, "Bearer 0123456789abcdef0123")]
        )));
        assert!(token.admits(&request("/live", &[(header::COOKIE, &cookie)])));
        assert!(!token.admits(&request("/live", &[])));
        assert!(!token.admits(&request(
            "/live",
            &[(header::AUTHORIZATION, "Bearer 0123456789abcdef0124")]
        )));
        // The cookie is not the token, and the token is not a cookie.
        assert!(!token.admits(&request(
            "/live",
            &[(header::COOKIE, "quiver_token=0123456789abcdef0123")]
        )));
        assert!(!token.admits(&request(
            "/",
            &[(header::AUTHORIZATION, &format!("Bearer {}", token.cookie))]
        )));
    }

    #[test]
    fn the_token_in_the_query_becomes_a_strict_http_only_cookie() {
        let token = HttpToken::new("s3cret token/+".into());
        // Percent-encoded as a browser would send it.
        let given = "/?rate=10&token=s3cret%20token%2F%2B&overlays=0";
        let redirect = token.exchange(&request(given, &[])).expect("exchanged");
        assert_eq!(redirect.status(), StatusCode::SEE_OTHER);
        let headers = redirect.headers();
        assert_eq!(headers[header::LOCATION], "/?rate=10&overlays=0");
        let set = headers[header::SET_COOKIE].to_str().expect("ASCII");
        assert!(
            set.starts_with(&format!("{COOKIE}={};", token.cookie)),
            "{set}"
        );
        assert!(
            set.contains("HttpOnly") && set.contains("SameSite=Strict"),
            "{set}"
        );
        assert!(
            !set.contains("s3cret"),
            "the cookie is not the token: {set}"
        );

        let only = token.exchange(&request("/?token=s3cret%20token%2F%2B", &[]));
        assert_eq!(only.expect("exchanged").headers()[header::LOCATION], "/");
        for refused in [
            "/?token=wrong",
            "/?token=",
            "/",
            "/metrics?token=s3cret%20token%2F%2B",
        ] {
            assert!(
                token.exchange(&request(refused, &[])).is_none(),
                "{refused}"
            );
        }
    }
}
