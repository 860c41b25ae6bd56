//! Keeps `openapi.yaml` true: every route the server answers is in the spec and every
//! operation in the spec is a route, and every request example in the spec is accepted
//! by a running server.

use crate::common::{TestServer, formula_profile, unique};
use reqwest::Method;
use serde_json::{Value, json};
use std::collections::BTreeSet;

fn spec() -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    serde_yaml_ng::from_str(&text).expect("openapi.yaml parses")
}

const METHODS: [&str; 5] = ["get", "post", "put", "delete", "patch"];

#[test]
fn every_route_is_in_the_spec_and_back() {
    let spec = spec();
    assert_eq!(spec["openapi"].as_str().unwrap(), "3.1.0");
    let mut in_spec = BTreeSet::new();
    for (path, item) in spec["paths"].as_object().unwrap() {
        for m in METHODS {
            if item.get(m).is_some() {
                in_spec.insert((m.to_uppercase(), path.clone()));
            }
        }
    }
    let in_code: BTreeSet<(String, String)> = handfit::app::route_list()
        .into_iter()
        .map(|(m, p)| (m.as_str().to_string(), p.to_string()))
        .collect();
    let missing: Vec<_> = in_code.difference(&in_spec).collect();
    assert!(
        missing.is_empty(),
        "routes not in openapi.yaml: {missing:?}"
    );
    let extra: Vec<_> = in_spec.difference(&in_code).collect();
    assert!(
        extra.is_empty(),
        "openapi.yaml operations the server lacks: {extra:?}"
    );
}

#[test]
fn the_stream_documents_its_close_codes() {
    let spec = spec();
    let text = spec["paths"]["/v1/calibrations/{id}/stream"]["get"]["description"]
        .as_str()
        .unwrap();
    for code in [
        "1000", "1001", "1002", "1005", "1006", "1007", "1008", "1009", "4029",
    ] {
        assert!(text.contains(code), "close code {code} undocumented");
    }
}

/// Every route that can answer 429 lists it, as `rate_limited` with `Retry-After`, and
/// no other route does.
#[test]
fn rate_limited_routes_list_429_with_retry_after() {
    let spec = spec();
    let limited: BTreeSet<(String, String)> = handfit::http::rate_limited_routes()
        .into_iter()
        .map(|(m, p)| (m.as_str().to_lowercase(), p.to_string()))
        .collect();
    assert!(limited.len() >= 5, "{limited:?}");
    let component = &spec["components"]["responses"]["RateLimited"];
    assert!(
        component["description"]
            .as_str()
            .unwrap()
            .contains("rate_limited")
    );
    assert!(!component["headers"]["Retry-After"].is_null());
    for (path, item) in spec["paths"].as_object().unwrap() {
        for m in METHODS {
            let Some(op) = item.get(m) else { continue };
            let listed = op["responses"].get("429");
            if limited.contains(&(m.to_string(), path.clone())) {
                assert_eq!(
                    listed.and_then(|r| r["$ref"].as_str()),
                    Some("#/components/responses/RateLimited"),
                    "{m} {path}"
                );
            } else {
                assert!(listed.is_none(), "{m} {path} lists 429 but is not limited");
            }
        }
    }
}

/// A request body as it stands, unless it holds a base person whose name the server
/// already has or whose hand size is near one it has (an outside server may): then that
/// person gets a name of this run and a free hand size.
async fn fit_in(server: &TestServer, mut body: Value) -> Value {
    for key in ["recording", "profile"] {
        let Some(person) = body.get_mut(key) else {
            continue;
        };
        let stored = server.get_json("/v1/base-persons").await;
        let name = person["name"].as_str().unwrap().to_string();
        if stored["base_persons"]
            .as_array()
            .unwrap()
            .iter()
            .any(|b| b["name"] == name.as_str())
        {
            person["name"] = json!(unique(&name));
        }
        let h = person["hand_size_cm"].as_f64().unwrap();
        let [free] = server.free_hand_sizes([h]).await;
        if free != h {
            person["hand_size_cm"] = json!(free);
        }
    }
    body
}

#[tokio::test]
async fn every_request_example_is_accepted() {
    let server = TestServer::start();
    // Two base persons and a calibration of normalized frames for ids in paths.
    let mut base_ids = Vec::new();
    let sizes = server.free_hand_sizes([16.0, 19.0]).await;
    for (name, h) in ["spec-a", "spec-b"].into_iter().zip(sizes) {
        let resp = server
            .admin(Method::POST, "/v1/base-persons")
            .json(&json!({ "profile": formula_profile(&unique(name), h) }))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 201);
        let body: Value = resp.json().await.unwrap();
        base_ids.push(body["id"].as_str().unwrap().to_string());
    }
    let resp = server
        .post("/v1/calibrations")
        .json(&json!({ "user": unique("spec"), "fist": [[140.0, 145.0, 150.0, 155.0, 160.0]] }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let cal: Value = resp.json().await.unwrap();
    let cal_id = cal["id"].as_str().unwrap().to_string();

    // A stored client for an owner.
    let resp = server
        .admin(Method::POST, "/v1/clients")
        .json(&json!({ "name": unique("spec-client") }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let client: Value = resp.json().await.unwrap();
    let client_id = client["client"]["id"].as_str().unwrap().to_string();

    let spec = spec();
    let mut tried = 0;
    for (path, item) in spec["paths"].as_object().unwrap() {
        for m in METHODS {
            let Some(op) = item.get(m) else { continue };
            let Some(examples) =
                op["requestBody"]["content"]["application/json"]["examples"].as_object()
            else {
                continue;
            };
            let url_path = if path.starts_with("/v1/calibrations/") {
                path.replace("{id}", &cal_id)
            } else {
                path.replace("{id}", &base_ids[0])
                    .replace("{a}", &base_ids[0])
                    .replace("{b}", &base_ids[1])
            };
            for (name, example) in examples {
                let body = example["value"]
                    .to_string()
                    .replace("BASE_PERSON_ID", &base_ids[1])
                    .replace("CLIENT_ID", &client_id);
                let body = fit_in(&server, serde_json::from_str(&body).unwrap())
                    .await
                    .to_string();
                let method = Method::from_bytes(m.to_uppercase().as_bytes()).unwrap();
                let resp = server
                    .admin(method, &url_path)
                    .header("content-type", "application/json")
                    .body(body)
                    .send()
                    .await
                    .unwrap();
                let status = resp.status();
                let text = resp.text().await.unwrap();
                assert!(
                    status.is_success(),
                    "example {name} of {m} {path}: {status} {text}"
                );
                tried += 1;
            }
        }
    }
    assert!(tried >= 6, "only {tried} request examples found");
    let resp = server
        .admin(Method::DELETE, &format!("/v1/clients/{client_id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
}
