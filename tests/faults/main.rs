//! The fault suite: the real `handfit` binary under the faults it must survive, each
//! case bounded in time. It mounts file systems, holds locks, kills processes and
//! starts PostgreSQL, and waits out deadlines, so it runs as root, deliberately, and is
//! not part of `cargo test`: `cargo test --test faults`.
//!
//! - [`http`]: bodies that stall or trickle, bytes in flight past the budget, WebSocket
//!   upgrades that stall, and back-to-back reconnects against a small session limit.
//! - [`store`]: a full disk freed, a write lock held past the busy timeout, the
//!   database file removed, SIGKILL during concurrent writes, PostgreSQL killed and cut
//!   off.
#[allow(dead_code)]
#[path = "../it/common/mod.rs"]
mod common;

mod http;
mod store;

/// A server of our own for a fault case, with the per-client rate limits off: each case
/// is one client writing as fast as it can, and what it checks is the faults' effect,
/// not the limits' (tests/it/limits.rs checks those).
pub fn start_unlimited(args: &[&str], envs: &[(&str, &str)]) -> common::TestServer {
    let mut envs = envs.to_vec();
    envs.extend([("HANDFIT_FIT_RATE", "0"), ("HANDFIT_ESTIMATE_RATE", "0")]);
    common::TestServer::start_with(args, &envs)
}
