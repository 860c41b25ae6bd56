//! `handfit`: a calibration and estimation server that turns a 5-sensor data glove into
//! 15 finger joint angles, adapted to each user's hand size (see `METHOD.md` in the
//! project's documentation for the method).
//!
//! Layers, each in its own folder:
//! - [`estimation`]: the method, pure (no I/O, no async, no logging);
//! - [`sim`]: a simulated glove and hand that stand in for hardware;
//! - [`store`]: SQLite persistence of base persons, calibrations and sessions;
//! - [`http`]: REST routes, extractors and the problem+json error mapping;
//! - [`ws`]: the streaming protocol, the per-session state machine and the socket loop;
//! - [`app`]: state shared by the routes and the server builder (listener + shutdown);
//! - [`cli`]: the commands of the `handfit` binary.

pub mod app;
pub mod cli;
pub mod config;
pub mod estimation;
pub mod http;
pub mod metrics;
pub mod sim;
pub mod store;
pub mod ws;
