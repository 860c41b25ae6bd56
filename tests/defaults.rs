//! The bundled profiles of `profiles/`: loaded at the first start of a new database,
//! and only then, so base persons an admin deleted stay deleted across restarts.

mod common;

use common::{TestServer, formula_profile};
use reqwest::Method;
use serde_json::{Value, json};

/// `(id, name)` of every base person, by hand size.
async fn base_persons(server: &TestServer) -> Vec<(String, String)> {
    let resp = server.get("/v1/base-persons").send().await.unwrap();
    assert_eq!(resp.status(), 200);
    let body: Value = resp.json().await.unwrap();
    body["base_persons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| {
            (
                b["id"].as_str().unwrap().to_string(),
                b["name"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Restarts on the same database; the old process's pooled keep-alive connections
/// died with it.
fn restart(server: &mut TestServer) {
    server.restart();
    server.client = reqwest::Client::new();
}

async fn delete(server: &TestServer, id: &str) {
    let resp = server
        .admin(Method::DELETE, &format!("/v1/base-persons/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
}

#[tokio::test]
async fn bundled_profiles_are_loaded_once_into_a_new_database() {
    if std::env::var("HANDFIT_TEST_URL").is_ok() {
        eprintln!("skipped (needs its own server): bundled profiles at first start");
        return;
    }
    // No `--no-default-profiles`: the server runs in the repository, beside `profiles/`.
    let mut server = TestServer::start_with(&[], &[]);
    let loaded = base_persons(&server).await;
    let names: Vec<&str> = loaded.iter().map(|(_, n)| n.as_str()).collect();
    assert_eq!(
        names,
        ["synthetic-17.0", "synthetic-18.1", "synthetic-20.5"]
    );

    // A restart of a database that holds them does not load them a second time.
    restart(&mut server);
    assert_eq!(base_persons(&server).await, loaded);

    for (id, _) in &loaded {
        delete(&server, id).await;
    }
    assert!(base_persons(&server).await.is_empty());
    restart(&mut server);
    assert!(
        base_persons(&server).await.is_empty(),
        "deleted bundled base persons came back at restart"
    );

    // Nor do they come back once an admin's own base persons are gone too.
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": formula_profile("own", 19.0) }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let own = base_persons(&server).await;
    assert_eq!(own.len(), 1);
    delete(&server, &own[0].0).await;
    restart(&mut server);
    assert!(base_persons(&server).await.is_empty());
}
