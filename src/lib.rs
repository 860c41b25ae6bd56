//! `handfit`: a calibration and estimation server that turns a 5-sensor data glove into
//! 15 finger joint angles, adapted to each user's hand size (see `METHOD.md` in the
//! project's documentation for the method).
//!
//! Layers, each in its own folder, each depending only on those listed before it:
//! - [`estimation`]: the method, pure (no I/O, no async, no logging);
//! - [`sim`]: a simulated glove and hand that stand in for hardware;
//! - [`eval`]: the thesis's chapter 4 experiment, every method scored on held-out people;
//! - [`store`]: persistence of base persons, calibrations and sessions, in SQLite or
//!   PostgreSQL;
//! - [`service`]: the domain rules of the server (input checks, calibration, sessions,
//!   tokens), below both transports;
//! - [`http`]: REST routes, extractors and their problem+json errors;
//! - [`ws`]: the streaming protocol, the per-session state machine and the socket loop;
//! - [`state`]: what every route and session shares, passed once;
//! - [`app`]: the router assembled from both transports and the server builder
//!   (listener + shutdown); [`tls`], its HTTPS and `wss://` (certificate, handshake,
//!   reload);
//! - [`cli`]: the commands of the `handfit` binary; [`client`], the tools' client side
//!   (feature `tools`); [`bridge`], a real glove's serial port to a server (feature
//!   `tools`);
//! - [`admin`]: the web admin panel and the discovery routes (`/`, `/docs`,
//!   `/openapi.yaml`), all static;
//! - [`glove`]: the glove bridge's protocol layer (LucidGloves / OpenGloves serial
//!   lines, the driver's answers, OSC to VRChat), pure, beside the estimation layer.
//!
//! Beside them: [`problem`] (the error codes every transport speaks), [`error_chain`]
//! (an error with its causes, for logs), [`config`],
//! [`metrics`], [`clock`].

pub mod admin;
pub mod app;
#[cfg(feature = "tools")]
pub mod bridge;
pub mod cli;
#[cfg(feature = "tools")]
pub mod client;
pub mod clock;
pub mod config;
pub mod error_chain;
pub mod estimation;
pub mod eval;
pub mod glove;
pub mod http;
pub mod metrics;
pub mod problem;
pub mod service;
pub mod sim;
pub mod state;
pub mod store;
pub mod tls;
pub mod ws;
