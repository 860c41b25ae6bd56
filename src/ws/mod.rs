//! The streaming protocol over WebSocket: typed messages ([`protocol`]), the
//! per-session state machine with no socket in it ([`machine`]) and the socket loop that
//! drives it ([`socket`]). The registry of live sessions is the service layer's
//! ([`crate::service::sessions::Sessions`]).
//!
//! `GET /v1/calibrations/{id}/stream` upgrades to a WebSocket after these checks, in
//! this order, each refused with problem+json before any upgrade: the query holds
//! nothing but `token` or `ticket` (400); a stream ticket when `?ticket=` is given
//! (403 when it is not good for this calibration, has expired or was used), else a
//! client token (`Authorization: Bearer` or `?token=`) when client tokens are set
//! (401/403); the `Origin` header, when present, must be the server's own (the origin
//! of the `Host` the request names: a page the server served) or one of
//! `--allowed-origins` (403; compared after normalizing case and default ports; a
//! request without `Origin` is not from a browser and is allowed); the calibration
//! must exist and be the caller's to see (404 otherwise, as if it did not exist); fewer than `--max-sessions` sessions may be live (503 `too_many_sessions`, also while the
//! server shuts down); the request must be a WebSocket upgrade (400).
//!
//! Close codes a session ends with (recorded in `GET /v1/sessions`; this table and the
//! one in `openapi.yaml` hold the same rows, a test checks it):
//!
//! | code | when |
//! |------|------|
//! | the client's own | the client closed: the server answers with the client's close code (1000 for a normal close) and records it |
//! | 1001 | the server is shutting down (every live session gets it) |
//! | 1002 | the client broke the WebSocket protocol (e.g. unmasked frames), or closed with a code a close frame may not carry (such as 1005 or 1006) |
//! | 1005 | recorded, not sent: the client's close frame carried no code (it is answered with a close frame without one) |
//! | 1006 | recorded, not sent: the connection ended without a close frame |
//! | 1007 | a text message that is not UTF-8 |
//! | 1008 | policy: silent for twice `--ws-idle-timeout` (it is pinged after one), or not reading its answers (more than `--ws-send-queue` answers waiting) |
//! | 1009 | a message over `--ws-max-message` bytes (64 KiB by default) |
//! | 4001 | the credential the stream was opened with was revoked (its token, or its client deleted): at once on the server that revoked it, within half a second on the others |
//! | 4004 | the stream's calibration was erased (`DELETE /v1/users/{user}`) |
//! | 4029 | the client sent messages faster than `--ws-max-frame-rate` per second (1000 by default) after a burst of `--ws-frame-burst` (1000); the reason says the limit. The answers to the messages before it are sent first |
//!
//! Bad frames, binary messages included, never close the session: each gets an error
//! frame. Flow control: the server answers every frame before reading much further, so
//! a client that sends faster than it reads is held back by TCP; when it still does not
//! read, its answers queue in the session up to `--ws-send-queue` and then it is closed
//! with 1008. Rate: a stream may send `--ws-max-frame-rate` messages per second after a
//! burst of `--ws-frame-burst` (the rule: [`crate::service::limits`]), whether it reads
//! or not; a client that keeps to its glove's rate, or waits for answers, never meets
//! it, and one past it is closed with 4029.

pub mod machine;
pub mod protocol;
pub mod socket;

/// The streaming route, in axum's path syntax.
pub const STREAM_PATH: &str = "/v1/calibrations/{id}/stream";

/// The close code of a stream that sent faster than its frame rate. An application
/// code (4000-4999), not the generic 1008 of the idle and non-reading closes, so that a
/// client can tell it apart and slow down rather than reconnect at the same pace; 29
/// as in HTTP's 429.
pub const CLOSE_FRAME_RATE: u16 = 4029;

/// The streaming routes, merged into the server's router by [`crate::app`].
pub fn routes() -> axum::Router<crate::state::AppState> {
    axum::Router::new().route(STREAM_PATH, axum::routing::get(socket::upgrade))
}

#[cfg(test)]
mod tests {
    /// The rows of the close-code table in this module's header.
    fn rows_here() -> Vec<String> {
        include_str!("mod.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! |"))
            .map(|l| format!("|{l}"))
            .collect()
    }

    #[test]
    fn the_close_code_tables_here_and_in_openapi_agree() {
        let spec: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(include_str!("../../openapi.yaml")).unwrap();
        let text = spec["paths"]["/v1/calibrations/{id}/stream"]["get"]["description"]
            .as_str()
            .unwrap();
        let in_spec: Vec<String> = text
            .lines()
            .map(str::trim)
            .filter(|l| l.starts_with('|'))
            .map(String::from)
            .collect();
        let here = rows_here();
        assert!(here.len() >= 8, "{here:?}");
        assert_eq!(here, in_spec);
        // And the table of the API guide.
        let guide: Vec<String> = include_str!("../../docs/api.md")
            .lines()
            .skip_while(|l| !l.starts_with("## WebSocket close codes"))
            .skip(1)
            .map(str::trim)
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .map(String::from)
            .collect();
        assert_eq!(here, guide, "docs/api.md close codes");
        // Every code the socket loop sends is in the table.
        for code in ["1001", "1002", "1007", "1008", "1009", "4029"] {
            assert!(
                here.iter().any(|r| r.starts_with(&format!("| {code} |"))),
                "{code}"
            );
        }
    }
}
