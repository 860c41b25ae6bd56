//! The integration tests, one binary: black-box tests of the real `handfit` binary over
//! HTTP and WebSocket ([`common`] starts it, or talks to `HANDFIT_TEST_URL`), and
//! property tests of the library's public interface.
mod common;

mod adaptive;
mod adaptive_path;
mod api;
#[cfg(feature = "tools")]
mod bridge;
mod bundled;
mod compat;
mod defaults;
mod durability;
mod enrollment;
mod estimation_props;
mod eval;
mod full_path;
mod hand_joints;
mod idempotency;
mod joints_path;
mod limits;
mod measured_hand_size;
mod openapi;
mod postgres;
mod principals;
mod readme;
mod reconnect;
mod shared_db;
mod sim;
#[cfg(feature = "tools")]
mod soak;
mod startup;
mod store;
mod tls;
mod ws;
