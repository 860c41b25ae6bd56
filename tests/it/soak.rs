//! `handfit soak` in-process for a few seconds against a server of its own, with every
//! kind of churn made frequent: the report has samples (memory and fds from /proc, the
//! database's size), no errors, and tokens were revoked and users erased. No figure of
//! speed or flatness is asserted (a few seconds cannot judge flatness: the verdict says
//! so).

use crate::common::TestServer;
use clap::Parser;
use handfit::cli::soak::{self, SoakArgs};

#[derive(Parser)]
struct Cmd {
    #[command(flatten)]
    args: SoakArgs,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_short_soak_churns_without_errors() {
    let Some(server) = TestServer::start_local_only(
        "reads the server's /proc entry and database file",
        &["--session-retention-rows", "50"],
        &[],
    ) else {
        return;
    };
    let pid = server.pid().to_string();
    let database = server.database_path();
    let args = Cmd::parse_from([
        "soak",
        "--url",
        &server.url,
        "--admin-token",
        &server.admin_token,
        "--duration",
        "6s",
        "--sample",
        "1s",
        "--sessions",
        "6",
        "--clients",
        "3",
        "--calibrations-per-client",
        "2",
        "--lifetime-min",
        "1s",
        "--lifetime-max",
        "3s",
        "--calibration-every",
        "200ms",
        "--principal-every",
        "300ms",
        "--pid",
        &pid,
        "--database",
        database.to_str().unwrap(),
    ])
    .args;
    let report = soak::soak(args).await.expect("the soak ran");
    assert!(
        report.errors.is_empty(),
        "errors {:?}, e.g. {:?}",
        report.errors,
        report.error_examples
    );
    assert_eq!(report.totals.errors, 0);
    assert_eq!(report.totals.refused_below_limit, 0);
    assert!(!report.samples.is_empty());
    for s in &report.samples {
        assert!(s.rss_bytes.is_some_and(|v| v > 0), "{s:?}");
        assert!(s.fds.is_some_and(|v| v > 0), "{s:?}");
        assert!(s.db_bytes.is_some_and(|v| v > 0), "{s:?}");
    }
    let t = &report.totals;
    assert!(t.sessions_opened > 0 && t.frames_answered > 0, "{t:?}");
    // A rotated token is revoked later, unless its client was deleted first.
    assert!(t.rotations > 0 && t.revocations > 0, "{t:?}");
    assert!(t.erasures > 0 && t.calibrations_erased > 0, "{t:?}");
    assert!(
        t.clients_deleted >= 3,
        "every client is deleted at the end: {t:?}"
    );
    // Every session that opened ended, normally or by an expected close.
    assert_eq!(t.sessions_opened, t.sessions_closed, "{t:?}");
    // What the run created, it deleted: no stored client and no calibration is left.
    let clients = server
        .admin(reqwest::Method::GET, "/v1/clients")
        .send()
        .await
        .unwrap()
        .json::<serde_json::Value>()
        .await
        .unwrap();
    let stored: Vec<_> = clients["clients"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["name"].as_str().is_some_and(|n| n.starts_with("soak-")))
        .filter(|c| c["deleted_at"].is_null())
        .collect();
    assert!(stored.is_empty(), "{stored:?}");
    let calibrations = server
        .admin(reqwest::Method::GET, "/v1/calibrations")
        .send()
        .await
        .unwrap()
        .json::<serde_json::Value>()
        .await
        .unwrap();
    assert_eq!(
        calibrations["calibrations"].as_array().map(Vec::len),
        Some(0),
        "{calibrations}"
    );
}
