//! The real binary on PostgreSQL (`--database-url postgres://...`): the same API and
//! errors as on SQLite, the same durability (a restart and a SIGKILL lose no
//! acknowledged write), and replicas on one database that see each other's writes at
//! once, bundled profiles loaded once however many start together. (The whole
//! black-box suite runs against a server on PostgreSQL through `HANDFIT_TEST_URL`:
//! see docs/storage.md.)

use crate::common::pg;
use crate::common::{TestServer, expect_problem, formula_fist, formula_profile};
use reqwest::Method;
use serde_json::{Value, json};

/// A server of our own on a fresh PostgreSQL database, with these extra flags; the URL
/// too, for replicas. `None` when the tests have no PostgreSQL (or run against an
/// outside server), after saying so.
async fn on_postgres(args: &[&str]) -> Option<(TestServer, String)> {
    if !crate::common::local_only("starts servers of its own on PostgreSQL") {
        return None;
    }
    let url = pg::server()?.fresh_database().await;
    Some((start(&url, args), url))
}

fn start(url: &str, args: &[&str]) -> TestServer {
    let mut all = vec!["--database-url", url];
    all.extend_from_slice(args);
    TestServer::start_with(&all, &[])
}

async fn add_profile(server: &TestServer, name: &str, h: f64) -> reqwest::Response {
    server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": formula_profile(name, h) }))
        .send()
        .await
        .unwrap()
}

async fn created_id(resp: reqwest::Response) -> String {
    let status = resp.status();
    let body: Value = resp.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    body["id"].as_str().unwrap().to_string()
}

async fn calibrate(server: &TestServer, h: f64, mode: Value) -> Value {
    let resp = server
        .post("/v1/calibrations")
        .json(&json!({ "user": "u", "fist": formula_fist(h), "mode": mode }))
        .send()
        .await
        .unwrap();
    let status = resp.status();
    let body: Value = resp.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    body
}

async fn get_json(server: &TestServer, path: &str) -> Value {
    let resp = server
        .get(path)
        .bearer_auth(&server.admin_token)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200, "GET {path}");
    resp.json().await.unwrap()
}

#[tokio::test]
async fn the_api_on_postgres_answers_as_on_sqlite_and_keeps_everything_across_a_restart() {
    let Some((mut server, _)) = on_postgres(&["--no-default-profiles"]).await else {
        return;
    };
    let ready = server.get("/readyz").send().await.unwrap();
    assert_eq!(ready.status(), 200);
    let mut bases = Vec::new();
    for (i, h) in [16.5, 18.0, 19.5].into_iter().enumerate() {
        bases.push(created_id(add_profile(&server, &format!("pg-{i}"), h).await).await);
    }
    // The same refusals, with the same codes and sentences.
    let dup = add_profile(&server, "pg-0", 25.0).await;
    let p = expect_problem(dup, 409, "conflict").await;
    assert_eq!(p["detail"], "a base person named \"pg-0\" exists already");
    let near = add_profile(&server, "pg-near", 18.02).await;
    let p = expect_problem(near, 409, "conflict").await;
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("same hand size (18 cm)"),
        "{p}"
    );
    let personalized = calibrate(&server, 17.2, json!("personalized")).await;
    let fixed = calibrate(&server, 17.2, json!({ "fixed": bases[1] })).await;
    let cals = [
        personalized["id"].as_str().unwrap().to_string(),
        fixed["id"].as_str().unwrap().to_string(),
    ];
    let renamed = server
        .admin(Method::PATCH, &format!("/v1/base-persons/{}", bases[2]))
        .json(&json!({ "name": "pg-renamed" }))
        .send()
        .await
        .unwrap();
    assert_eq!(renamed.status(), 200);
    let estimate = async |server: &TestServer| -> Value {
        let resp = server
            .post(&format!("/v1/calibrations/{}/estimate", cals[0]))
            .json(&json!({ "frames": [[60.0, 70.0, 80.0, 90.0, 100.0]] }))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200);
        resp.json().await.unwrap()
    };
    let mut before = Vec::new();
    for id in &bases {
        before.push(get_json(&server, &format!("/v1/base-persons/{id}")).await);
    }
    for id in &cals {
        before.push(get_json(&server, &format!("/v1/calibrations/{id}")).await);
    }
    before.push(get_json(&server, "/v1/calibrations?user=u").await);
    before.push(get_json(&server, "/v1/base-persons").await);
    let est_before = estimate(&server).await;

    server.restart();

    let mut after = Vec::new();
    for id in &bases {
        after.push(get_json(&server, &format!("/v1/base-persons/{id}")).await);
    }
    for id in &cals {
        after.push(get_json(&server, &format!("/v1/calibrations/{id}")).await);
    }
    after.push(get_json(&server, "/v1/calibrations?user=u").await);
    after.push(get_json(&server, "/v1/base-persons").await);
    assert_eq!(before, after);
    assert_eq!(est_before, estimate(&server).await);
    let resp = server
        .client
        .delete(server.http(&format!("/v1/calibrations/{}", cals[1])))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    let resp = server
        .get(&format!("/v1/calibrations/{}", cals[1]))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
}

#[tokio::test]
async fn replicas_on_one_postgres_database_use_each_others_writes_at_once() {
    let Some((a, url)) = on_postgres(&["--no-default-profiles"]).await else {
        return;
    };
    let b = start(&url, &["--no-default-profiles"]);
    created_id(add_profile(&a, "p-17", 17.0).await).await;
    created_id(add_profile(&a, "p-20", 20.0).await).await;
    let used = |cal: &Value| -> Vec<f64> {
        cal["base_persons"]
            .as_array()
            .unwrap()
            .iter()
            .map(|u| u["hand_size_cm"].as_f64().unwrap())
            .collect()
    };
    assert_eq!(
        used(&calibrate(&b, 18.5, json!("personalized")).await),
        [20.0, 17.0]
    );
    // Added through A: used by B's next calibration.
    let mid = created_id(add_profile(&a, "p-18.8", 18.8).await).await;
    assert_eq!(
        used(&calibrate(&b, 18.5, json!("personalized")).await),
        [18.8, 17.0]
    );
    // Deleted through A: gone for B.
    let resp = a
        .admin(Method::DELETE, &format!("/v1/base-persons/{mid}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    let cal = calibrate(&b, 18.5, json!("personalized")).await;
    assert_eq!(used(&cal), [20.0, 17.0]);
    // A calibration B has prepared and A deletes is refused by B.
    let id = cal["id"].as_str().unwrap();
    let estimate = || {
        b.post(&format!("/v1/calibrations/{id}/estimate"))
            .json(&json!({ "frames": [[20, 20, 20, 20, 20]] }))
            .send()
    };
    assert_eq!(estimate().await.unwrap().status(), 200);
    let resp = a
        .client
        .delete(a.http(&format!("/v1/calibrations/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    expect_problem(estimate().await.unwrap(), 404, "not_found").await;
    // The same name through both at once: one is stored, the other is a conflict.
    let (ra, rb) = tokio::join!(add_profile(&a, "both", 23.0), add_profile(&b, "both", 24.0));
    let mut statuses = [ra.status().as_u16(), rb.status().as_u16()];
    statuses.sort();
    assert_eq!(statuses, [201, 409]);
}

#[tokio::test]
async fn replicas_starting_together_on_a_new_database_load_the_bundled_profiles_once() {
    if !crate::common::local_only("starts servers of its own on PostgreSQL") {
        return;
    }
    let Some(server) = pg::server() else { return };
    let url = server.fresh_database().await;
    let replicas: Vec<TestServer> = std::thread::scope(|s| {
        let started: Vec<_> = (0..3).map(|_| s.spawn(|| start(&url, &[]))).collect();
        started.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let bundled = handfit::service::bundled::embedded(handfit::service::bundled::PROFILE_SUFFIX);
    for r in &replicas {
        let list = get_json(r, "/v1/base-persons").await;
        assert_eq!(
            list["base_persons"].as_array().unwrap().len(),
            bundled.len(),
            "{list}"
        );
    }
}

#[tokio::test]
async fn sigkill_of_a_server_on_postgres_loses_no_acknowledged_write() {
    let Some((mut server, _)) = on_postgres(&["--no-default-profiles"]).await else {
        return;
    };
    let a = created_id(add_profile(&server, "kill-a", 12.0).await).await;
    let acked = crate::durability::writes_acknowledged_until_sigkill(&mut server, &a).await;
    crate::durability::acknowledged_writes_survive_a_restart(&mut server, &acked).await;
}

#[tokio::test]
async fn a_postgres_database_of_another_application_stops_the_start() {
    if !crate::common::local_only("starts the binary itself") {
        return;
    }
    let Some(server) = pg::server() else { return };
    let url = server.fresh_database().await;
    let mut conn = <sqlx::PgConnection as sqlx::Connection>::connect(&url)
        .await
        .unwrap();
    sqlx::Executor::execute(&mut conn, "CREATE TABLE orders (id BIGINT PRIMARY KEY)")
        .await
        .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args(["serve", "--addr", "127.0.0.1:0", "--admin-token", "t"])
        .args(["--database-url", &url])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("is not a handfit database"), "{stderr}");
    assert!(stderr.contains("\"orders\""), "{stderr}");
}
