//! The REST contract over HTTP only: base persons, hand-size model, covariance test,
//! calibrations, estimation, sessions, operations routes, and every kind of bad REST
//! input (each answered with problem+json, losing nothing stored).

use crate::common::{
    TestServer, assert_no_null, expect_created, expect_problem, expect_refused, formula_fist,
    formula_recording, unique,
};
use reqwest::Method;
use serde_json::{Value, json};

/// A fist of the formula profiles' shape for a hand of `h` cm (normalized units).
fn fist(h: f64) -> Vec<Value> {
    formula_fist(h).as_array().unwrap().clone()
}

/// Uploads a formula profile; returns its id.
async fn upload_profile(server: &TestServer, name: &str, h: f64) -> String {
    server.add_formula_profile(name, h).await
}

async fn base_count(server: &TestServer) -> usize {
    let body = server.get_json("/v1/base-persons").await;
    body["base_persons"].as_array().unwrap().len()
}

/// Calibrations listed, up to the listing's maximum.
async fn calibration_count(server: &TestServer) -> usize {
    let body: Value = server
        .get(&format!("/v1/calibrations?limit={MAX_LIST}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    body["calibrations"].as_array().unwrap().len()
}

/// The most calibrations one listing returns.
const MAX_LIST: usize = 1000;

async fn post_base_raw(server: &TestServer, body: String) -> reqwest::Response {
    server
        .admin(Method::POST, "/v1/base-persons")
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn base_person_lifecycle() {
    let server = TestServer::start();
    let before = base_count(&server).await;
    let [h_a, h_b, h_other] = server.free_hand_sizes([18.1, 19.4, 21.0]).await;
    let (name_a, name_b, name_b2, name_c) = (
        unique("lifecycle-a"),
        unique("lifecycle-b"),
        unique("lifecycle-b2"),
        unique("lifecycle-c"),
    );
    let rec = formula_recording(&name_a, h_a);
    let (id, created) = server.add_base_person(&json!({ "recording": rec })).await;
    let location = format!("/v1/base-persons/{id}");
    assert_eq!(created["name"], name_a.as_str());
    assert_eq!(created["hand_size_cm"], h_a);
    assert!(
        created["diagnostics"]["motions"]["standard"].is_object(),
        "{created}"
    );
    assert_eq!(created["motions"].as_array().unwrap().len(), 3);

    // GET one returns the stored profile; GET list the summary.
    let got: Value = server
        .get(&location)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(got["profile"], created["profile"]);
    let list = server.get_json("/v1/base-persons").await;
    let items = list["base_persons"].as_array().unwrap();
    assert_eq!(items.len(), before + 1);
    let item = items
        .iter()
        .find(|i| i["id"] == id.as_str())
        .unwrap_or_else(|| panic!("{id} not listed: {list}"));
    for key in ["name", "hand_size_cm", "motions", "created_at"] {
        assert!(item.get(key).is_some(), "summary lacks {key}: {list}");
    }

    // The fitted profile uploads as a profile (the form GET returns) under a new name
    // and hand size.
    let mut profile = got["profile"].clone();
    profile["name"] = json!(name_b);
    profile["hand_size_cm"] = json!(h_b);
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": profile }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let b: Value = resp.json().await.unwrap();
    assert!(b.get("diagnostics").is_none(), "{b}");
    let b_id = b["id"].as_str().unwrap().to_string();

    // Same name: 409; same hand size: 409; nothing added.
    let mut same_name = profile.clone();
    same_name["hand_size_cm"] = json!(h_other);
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": same_name }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 409, "conflict").await;
    let mut same_size = profile.clone();
    same_size["name"] = json!(name_c);
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": same_size }))
        .send()
        .await
        .unwrap();
    let p = expect_problem(resp, 409, "conflict").await;
    assert!(p["detail"].as_str().unwrap().contains("hand size"), "{p}");
    assert_eq!(base_count(&server).await, before + 2);

    // PUT replaces (renaming to a taken name is a conflict).
    let mut renamed = profile.clone();
    renamed["name"] = json!(name_a);
    let resp = server
        .admin(Method::PUT, &format!("/v1/base-persons/{b_id}"))
        .json(&json!({ "profile": renamed }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 409, "conflict").await;
    let mut replaced = profile.clone();
    replaced["name"] = json!(name_b2);
    let resp = server
        .admin(Method::PUT, &format!("/v1/base-persons/{b_id}"))
        .json(&json!({ "profile": replaced }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    let r: Value = resp.json().await.unwrap();
    assert_eq!(r["name"], name_b2.as_str());
    assert_eq!(r["id"], b_id.as_str());
    assert_eq!(r["created_at"], b["created_at"]);

    // PATCH renames and keeps the profile and the fit diagnostics (PUT drops them).
    let resp = server
        .admin(Method::PATCH, &location)
        .json(&json!({ "name": name_c }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    let patched: Value = resp.json().await.unwrap();
    assert_eq!(patched["name"], name_c.as_str());
    assert_eq!(patched["profile"]["name"], name_c.as_str());
    assert_eq!(patched["diagnostics"], created["diagnostics"]);
    let mut numbers = patched["profile"].clone();
    numbers["name"] = created["profile"]["name"].clone();
    assert_eq!(numbers, created["profile"], "only the name changed");
    assert_ne!(patched["updated_at"], created["updated_at"]);
    let resp = server
        .admin(Method::PATCH, &location)
        .json(&json!({ "name": name_b2 }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 409, "conflict").await;
    let resp = server
        .admin(Method::PATCH, &location)
        .json(&json!({ "name": " " }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 400, "invalid_input").await;
    let resp = server
        .admin(Method::PATCH, "/v1/base-persons/nobody")
        .json(&json!({ "name": "x" }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
    let resp = server
        .post(&location)
        .json(&json!({ "name": "x" }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 405, "method_not_allowed").await;

    // DELETE 204, then 404 for GET, PUT and DELETE.
    let resp = server
        .admin(Method::DELETE, &format!("/v1/base-persons/{b_id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    let resp = server
        .get(&format!("/v1/base-persons/{b_id}"))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
    let resp = server
        .admin(Method::DELETE, &format!("/v1/base-persons/{b_id}"))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
    let resp = server
        .admin(Method::PUT, "/v1/base-persons/no-such-id")
        .json(&json!({ "profile": profile }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
    assert_eq!(base_count(&server).await, before + 1);
}

/// Every bad base-person body: a clear 4xx problem, and nothing stored.
#[tokio::test]
async fn bad_base_person_bodies_are_refused() {
    let server = TestServer::start();
    let before = base_count(&server).await;
    let [h, h_profile] = server.free_hand_sizes([18.0, 20.0]).await;
    // The hand size as the body spells it, for the case that breaks it.
    let h_field = format!("\"hand_size_cm\":{}", json!(h));
    let rec = formula_recording(&unique("bad-input"), h);
    let with = |f: &dyn Fn(&mut Value)| {
        let mut r = rec.clone();
        f(&mut r);
        json!({ "recording": r }).to_string()
    };
    let valid = with(&|_| {});
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "malformed JSON",
            valid[..valid.len() / 2].to_string(),
            "JSON",
        ),
        ("not JSON at all", "recording=yes".into(), "JSON"),
        ("empty body", String::new(), "empty"),
        (
            "four sensors in a fist frame",
            with(&|r| r["fist"][0] = json!([1.0, 2.0, 3.0, 4.0])),
            "expected 5",
        ),
        (
            "four fingers of angles",
            with(&|r| {
                let rows =
                    r["motions"]["standard"][0][0]["angles"].as_array().unwrap()[..4].to_vec();
                r["motions"]["standard"][0][0]["angles"] = json!(rows);
            }),
            "expected 5",
        ),
        (
            "two joints in a finger",
            with(&|r| r["motions"]["standard"][0][0]["angles"][1] = json!([1.0, 2.0])),
            "expected 3",
        ),
        (
            "a number that is not finite",
            valid.replacen(&h_field, "\"hand_size_cm\":1e999", 1),
            "out of range",
        ),
        (
            "a sensor value out of range",
            with(&|r| r["fist"][0][2] = json!(5000.0)),
            "sensor 3",
        ),
        (
            "an angle out of range",
            with(&|r| r["motions"]["standard"][0][0]["angles"][0][0] = json!(400.0)),
            "range",
        ),
        (
            "a hand size out of range",
            with(&|r| r["hand_size_cm"] = json!(55.0)),
            "hand_size_cm",
        ),
        (
            "an unknown field",
            with(&|r| r["gender"] = json!("x")),
            "unknown field",
        ),
        (
            "neither recording nor profile",
            json!({ "person": rec }).to_string(),
            "unknown variant",
        ),
        (
            "too few trials",
            with(&|r| {
                let t = r["motions"]["standard"].as_array().unwrap()[..2].to_vec();
                r["motions"]["standard"] = json!(t);
            }),
            "trials",
        ),
        (
            "too few frames",
            with(&|r| {
                let f = r["motions"]["tripod"][1].as_array().unwrap()[..2].to_vec();
                r["motions"]["tripod"][1] = json!(f);
            }),
            "frames",
        ),
        ("no fist frames", with(&|r| r["fist"] = json!([])), "fist"),
    ];
    assert!(
        valid.contains(&h_field),
        "template has the hand size to break"
    );
    expect_refused(cases, || server.admin(Method::POST, "/v1/base-persons")).await;
    // JSON without the JSON content type.
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .header("content-type", "text/plain")
        .body(valid.clone())
        .send()
        .await
        .unwrap();
    expect_problem(resp, 415, "unsupported_media_type").await;
    // JSON declared in a charset other than UTF-8 is not read as UTF-8 regardless.
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .header("content-type", "application/json; charset=latin1")
        .body(valid.clone())
        .send()
        .await
        .unwrap();
    let p = expect_problem(resp, 415, "unsupported_media_type").await;
    assert!(p["detail"].as_str().unwrap().contains("latin1"), "{p}");
    assert_eq!(
        base_count(&server).await,
        before,
        "a refused body stored something"
    );

    // A profile with a broken covariance (not symmetric) is refused too.
    let ok = post_base_raw(&server, valid).await;
    assert_eq!(ok.status(), 201);
    let stored: Value = ok.json().await.unwrap();
    let mut profile = stored["profile"].clone();
    profile["name"] = json!(unique("bad-profile"));
    profile["hand_size_cm"] = json!(h_profile);
    profile["motions"]["standard"]["points"][0]["cov"][0][1] = json!(1234.5);
    let resp = post_base_raw(&server, json!({ "profile": profile }).to_string()).await;
    let p = expect_problem(resp, 400, "invalid_input").await;
    assert!(p["detail"].as_str().unwrap().contains("symmetric"), "{p}");
    assert_eq!(base_count(&server).await, before + 1);
}

#[tokio::test]
async fn body_over_the_limit_is_413() {
    use std::io::{Read, Write};
    let server = TestServer::start();
    let before = base_count(&server).await;
    // Announce 9 MiB, over the default 8 MiB: the answer comes before the body is read
    // (a client sending it all would meet a closed connection).
    let addr = server.url.trim_start_matches("http://").to_string();
    let mut stream = std::net::TcpStream::connect(&addr).unwrap();
    let head = format!(
        "POST /v1/base-persons HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{{\"recording\": ",
        server.admin_token,
        9 * 1024 * 1024
    );
    stream.write_all(head.as_bytes()).unwrap();
    stream
        .set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    let mut answer = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&answer).contains("}") {
        match stream.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => answer.extend_from_slice(&buf[..n]),
        }
    }
    let text = String::from_utf8_lossy(&answer).to_string();
    assert!(text.starts_with("HTTP/1.1 413"), "{text}");
    assert!(
        text.to_ascii_lowercase()
            .contains("content-type: application/problem+json"),
        "{text}"
    );
    let body: Value = serde_json::from_str(text.split("\r\n\r\n").nth(1).unwrap()).unwrap();
    assert_eq!(body["code"], "payload_too_large");
    assert!(
        body["detail"].as_str().unwrap().contains("8388608"),
        "{body}"
    );
    assert_eq!(base_count(&server).await, before);
}

#[tokio::test]
async fn admin_writes_need_the_admin_token() {
    let server = TestServer::start();
    let before = base_count(&server).await;
    // Small bodies: the server answers 401 before reading a body, and a large one would
    // still be in flight when it closes the connection.
    let body = json!({ "recording": { "name": "auth" } });
    let resp = server
        .post("/v1/base-persons")
        .json(&body)
        .send()
        .await
        .unwrap();
    let resp_headers = resp.headers().clone();
    expect_problem(resp, 401, "unauthorized").await;
    assert_eq!(resp_headers["www-authenticate"], "Bearer");
    let resp = server
        .post("/v1/base-persons")
        .bearer_auth("not-the-token")
        .json(&body)
        .send()
        .await
        .unwrap();
    expect_problem(resp, 403, "forbidden").await;
    let resp = server
        .post("/v1/base-persons")
        .header("authorization", "Basic YWRtaW46YWRtaW4=")
        .json(&body)
        .send()
        .await
        .unwrap();
    expect_problem(resp, 401, "unauthorized").await;
    for (method, path) in [
        (Method::DELETE, "/v1/base-persons/x"),
        (Method::PUT, "/v1/base-persons/x"),
        (Method::GET, "/v1/sessions"),
    ] {
        let resp = server
            .client
            .request(method, server.http(path))
            .send()
            .await
            .unwrap();
        expect_problem(resp, 401, "unauthorized").await;
    }
    assert_eq!(base_count(&server).await, before);
}

#[tokio::test]
async fn client_tokens_guard_client_endpoints() {
    let Some(server) = TestServer::start_local_only(
        "sets HANDFIT_CLIENT_TOKENS",
        &["--no-default-profiles"],
        &[("HANDFIT_CLIENT_TOKENS", "tok-one, tok-two")],
    ) else {
        return;
    };
    let resp = server.get("/v1/base-persons").send().await.unwrap();
    expect_problem(resp, 401, "unauthorized").await;
    let resp = server
        .get("/v1/calibrations")
        .bearer_auth("tok-three")
        .send()
        .await
        .unwrap();
    expect_problem(resp, 403, "forbidden").await;
    for tok in ["tok-one", "tok-two", crate::common::ADMIN_TOKEN] {
        let resp = server
            .get("/v1/calibrations")
            .bearer_auth(tok)
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200, "token {tok}");
    }
    // A client token is not the admin token.
    let resp = server
        .post("/v1/base-persons")
        .bearer_auth("tok-one")
        .json(&json!({ "recording": { "name": "x" } }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 403, "forbidden").await;
    // Operations routes stay open.
    assert_eq!(server.get("/healthz").send().await.unwrap().status(), 200);
}

#[tokio::test]
async fn cors_allows_only_configured_origins() {
    let Some(server) = TestServer::start_local_only(
        "sets --allowed-origins",
        &[
            "--no-default-profiles",
            "--allowed-origins",
            "https://admin.example",
        ],
        &[],
    ) else {
        return;
    };
    let preflight = |origin: &'static str| {
        server
            .client
            .request(Method::OPTIONS, server.http("/v1/base-persons"))
            .header("origin", origin)
            .header("access-control-request-method", "POST")
            .header(
                "access-control-request-headers",
                "authorization, content-type",
            )
            .send()
    };
    let ok = preflight("https://admin.example").await.unwrap();
    assert!(ok.status().is_success(), "{}", ok.status());
    assert_eq!(
        ok.headers()["access-control-allow-origin"],
        "https://admin.example"
    );
    let methods = ok.headers()["access-control-allow-methods"]
        .to_str()
        .unwrap()
        .to_string();
    assert!(methods.contains("POST"), "{methods}");
    let other = preflight("https://evil.example").await.unwrap();
    assert!(other.headers().get("access-control-allow-origin").is_none());
    let get = server
        .get("/v1/base-persons")
        .header("origin", "https://admin.example")
        .send()
        .await
        .unwrap();
    assert_eq!(
        get.headers()["access-control-allow-origin"],
        "https://admin.example"
    );
    let get = server
        .get("/v1/base-persons")
        .header("origin", "https://evil.example")
        .send()
        .await
        .unwrap();
    assert!(get.headers().get("access-control-allow-origin").is_none());
}

/// Ten normalized frames rising through the formula profiles' range.
fn frames() -> Vec<Value> {
    (0..10)
        .map(|k| {
            json!(
                (0..5)
                    .map(|i| 12.0 * k as f64 + i as f64)
                    .collect::<Vec<f64>>()
            )
        })
        .collect()
}

/// Estimates: one per frame, in order, both estimators, no nulls, a ratio for each of
/// the formula profiles' two motions.
async fn check_estimates(server: &TestServer, cal_id: &str, frames: &[Value]) {
    for estimator in ["likelihood", "euclidean"] {
        let resp = server
            .post(&format!("/v1/calibrations/{cal_id}/estimate"))
            .json(&json!({ "frames": frames, "estimator": estimator }))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200);
        let out: Value = resp.json().await.unwrap();
        assert_no_null(&out, "$");
        let est = out["estimates"].as_array().unwrap();
        assert_eq!(est.len(), frames.len());
        for e in est {
            let rows = e["angles"].as_array().unwrap();
            assert_eq!(rows.len(), 5);
            assert!(rows.iter().all(|r| r.as_array().unwrap().len() == 3));
            let ratios = e["ratios"].as_object().unwrap();
            assert_eq!(ratios.len(), 2, "{e}");
            let sum: f64 = ratios.values().map(|r| r.as_f64().unwrap()).sum();
            assert!((sum - 1.0).abs() < 1e-6, "ratios sum to {sum}");
        }
    }
}

/// The personalized path from nothing: refused with fewer than two base persons, then
/// built from exactly the three uploaded here.
#[tokio::test]
async fn personalized_calibration_from_an_empty_database() {
    let Some(server) = TestServer::start_local_only(
        "needs a fresh empty database (counts from zero base persons)",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let fist = fist(18.6);

    // No base persons, then one: a personalized calibration is refused.
    let body = json!({ "user": "u1", "fist": fist, "mode": "personalized" });
    let resp = server
        .post("/v1/calibrations")
        .json(&body)
        .send()
        .await
        .unwrap();
    expect_problem(resp, 409, "insufficient_base_persons").await;
    let a = upload_profile(&server, "cal-a", 17.0).await;
    let resp = server
        .post("/v1/calibrations")
        .json(&body)
        .send()
        .await
        .unwrap();
    expect_problem(resp, 409, "insufficient_base_persons").await;
    let resp = server.get("/v1/hand-size-model").send().await.unwrap();
    expect_problem(resp, 409, "insufficient_base_persons").await;

    let b = upload_profile(&server, "cal-b", 18.1).await;
    let c = upload_profile(&server, "cal-c", 20.5).await;
    let ids = [a, b, c];

    let hsm: Value = server
        .get("/v1/hand-size-model")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_no_null(&hsm, "$");
    assert_eq!(hsm["points"].as_array().unwrap().len(), 3);

    let resp = server
        .post("/v1/calibrations")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let cal: Value = resp.json().await.unwrap();
    assert_no_null(&cal, "$");
    let used = cal["base_persons"].as_array().unwrap();
    assert!(!used.is_empty());
    for u in used {
        assert!(ids.contains(&u["id"].as_str().unwrap().to_string()), "{u}");
    }
    check_estimates(&server, cal["id"].as_str().unwrap(), &frames()).await;
}

#[tokio::test]
async fn calibration_estimate_and_listing() {
    let server = TestServer::start();
    let before = base_count(&server).await;
    let fist = fist(18.6);
    let (user, other_user) = (unique("u1"), unique("u2"));
    let [h_a, h_b, h_c] = server.free_hand_sizes([17.0, 18.1, 20.5]).await;
    let a = upload_profile(&server, &unique("cal-a"), h_a).await;
    let b = upload_profile(&server, &unique("cal-b"), h_b).await;
    let c = upload_profile(&server, &unique("cal-c"), h_c).await;

    let hsm: Value = server
        .get("/v1/hand-size-model")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_no_null(&hsm, "$");
    assert!(
        hsm["a"].is_f64() && hsm["b"].is_f64() && hsm["r2"].is_f64(),
        "{hsm}"
    );
    assert_eq!(hsm["points"].as_array().unwrap().len(), before + 3);

    // A personalized calibration over whatever base persons the server holds.
    let body = json!({ "user": user, "fist": fist, "mode": "personalized" });
    let resp = server
        .post("/v1/calibrations")
        .json(&body)
        .send()
        .await
        .unwrap();
    let (cal_id, cal) = expect_created(resp, "/v1/calibrations").await;
    let location = format!("/v1/calibrations/{cal_id}");
    assert_eq!(cal["user"], user.as_str());
    assert!(
        cal["hand_size_cm"].is_f64() && cal["extrapolated"].is_boolean(),
        "{cal}"
    );
    assert!(cal["model"]["motions"]["standard"].is_object(), "{cal}");
    let stored = server.get_json("/v1/base-persons").await;
    let stored: Vec<&str> = stored["base_persons"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["id"].as_str().unwrap())
        .collect();
    let used = cal["base_persons"].as_array().unwrap();
    assert!(!used.is_empty());
    for u in used {
        assert!(stored.contains(&u["id"].as_str().unwrap()), "{u}");
        assert!(u["weight"].is_f64() && u["hand_size_cm"].is_f64(), "{u}");
    }
    let got: Value = server
        .get(&location)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(got, cal);

    // Fixed mode by id; an unknown id is 404.
    let resp = server
        .post("/v1/calibrations")
        .json(&json!({ "user": user, "fist": fist, "mode": { "fixed": b } }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let fixed: Value = resp.json().await.unwrap();
    assert_eq!(fixed["base_persons"].as_array().unwrap().len(), 1);
    assert_eq!(fixed["base_persons"][0]["id"], b.as_str());
    let resp = server
        .post("/v1/calibrations")
        .json(&json!({ "user": user, "fist": fist, "mode": { "fixed": "nobody" } }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;

    // Covariance test between two base persons.
    let resp = server
        .get(&format!(
            "/v1/base-persons/{a}/covariance-test/{c}?alpha=0.001"
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    let test: Value = resp.json().await.unwrap();
    assert_no_null(&test, "$");
    assert_eq!(test["alpha"], 0.001);
    let standard = &test["motions"]["standard"];
    assert!(standard["equal"].is_boolean(), "{test}");
    let point = &standard["points"][0];
    for key in ["chi2", "df", "p_value"] {
        assert!(point.get(key).is_some(), "point lacks {key}: {point}");
    }
    for (q, code, status) in [
        ("?alpha=2", "invalid_input", 400),
        ("?alpha=abc", "invalid_input", 400),
        ("?beta=1", "invalid_input", 400),
    ] {
        let resp = server
            .get(&format!("/v1/base-persons/{a}/covariance-test/{c}{q}"))
            .send()
            .await
            .unwrap();
        expect_problem(resp, status, code).await;
    }
    let resp = server
        .get(&format!("/v1/base-persons/{a}/covariance-test/nobody"))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;

    // Estimates from the fixed calibration: its model is base person b's alone,
    // whatever else the server holds.
    let frames = frames();
    let fixed_id = fixed["id"].as_str().unwrap();
    check_estimates(&server, fixed_id, &frames).await;

    // Listing by user, deleting.
    let list: Value = server
        .get(&format!("/v1/calibrations?user={user}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list["calibrations"].as_array().unwrap().len(), 2);
    let list: Value = server
        .get(&format!("/v1/calibrations?user={other_user}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list["calibrations"].as_array().unwrap().len(), 0);

    // Deleting a base person leaves calibrations made from it working.
    let resp = server
        .admin(Method::DELETE, &format!("/v1/base-persons/{b}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    let resp = server
        .post(&format!("/v1/calibrations/{fixed_id}/estimate"))
        .json(&json!({ "frames": [frames[0]] }))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);

    let resp = server
        .client
        .delete(server.http(&location))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 204);
    let resp = server.get(&location).send().await.unwrap();
    expect_problem(resp, 404, "not_found").await;
    let resp = server
        .post(&format!("/v1/calibrations/{cal_id}/estimate"))
        .json(&json!({ "frames": [frames[0]] }))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
}

#[tokio::test]
async fn bad_calibration_and_estimate_bodies_are_refused() {
    let server = TestServer::start();
    let calibrations_before = calibration_count(&server).await;
    assert!(
        calibrations_before < MAX_LIST,
        "the listing must have room to show a stored calibration"
    );
    let [h_a, h_b] = server.free_hand_sizes([17.0, 20.0]).await;
    upload_profile(&server, &unique("bad-cal-a"), h_a).await;
    upload_profile(&server, &unique("bad-cal-b"), h_b).await;
    let fist = fist(18.6);
    let raw_fist = json!([[1000, 1100, 1200, 1300, 1400]]);
    let user = unique("bad");
    let ok = json!({ "user": user, "fist": fist });
    let cases: Vec<(&str, String, &str)> = vec![
        ("malformed JSON", "{\"user\": \"bad\", \"fist\": [[1,2".into(), "JSON"),
        ("six sensors", json!({"user": user, "fist": [[1, 2, 3, 4, 5, 6]]}).to_string(), "expected 5"),
        ("not finite", ok.to_string().replacen("[[", "[[1e999,", 1), "out of range"),
        ("normalized value out of range", json!({"user": user, "fist": [[10, 20, 900, 30, 40]]}).to_string(), "sensor 3"),
        ("no fist", json!({"user": user, "fist": []}).to_string(), "fist"),
        ("empty user", json!({"user": " ", "fist": fist}).to_string(), "user"),
        ("unknown field", json!({"user": user, "fist": fist, "hand": 1}).to_string(), "unknown field"),
        ("unknown mode", json!({"user": user, "fist": fist, "mode": "best"}).to_string(), "unknown variant"),
        (
            "raw fist out of the 12-bit range",
            json!({"user": user, "fist": [[100, 200, 5000, 300, 400]], "normalization": {"coefficients": [[0.05, -10.0], [0.05, -10.0], [0.05, -10.0], [0.05, -10.0], [0.05, -10.0]]}}).to_string(),
            "raw",
        ),
        (
            "zero normalization gain",
            json!({"user": user, "fist": raw_fist, "normalization": {"coefficients": [[0.0, 1.0], [0.05, -10.0], [0.05, -10.0], [0.05, -10.0], [0.05, -10.0]]}}).to_string(),
            "zero",
        ),
        (
            "missing normalization sample",
            json!({"user": user, "fist": raw_fist, "normalization": {"samples": {"0": [1, 2, 3, 4, 5], "30": [1, 2, 3, 4, 5], "60": [1, 2, 3, 4, 5]}}}).to_string(),
            "90",
        ),
    ];
    expect_refused(cases, || server.post("/v1/calibrations")).await;
    assert_eq!(calibration_count(&server).await, calibrations_before);

    let resp = server
        .post("/v1/calibrations")
        .json(&ok)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let cal: Value = resp.json().await.unwrap();
    let path = format!("/v1/calibrations/{}/estimate", cal["id"].as_str().unwrap());
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "four sensors",
            json!({"frames": [[1, 2, 3, 4]]}),
            "expected 5",
        ),
        (
            "out of range",
            json!({"frames": [fist[0], [1, 2, 3, 4, 1000]]}),
            "frame 1",
        ),
        ("no frames", json!({"frames": []}), "frames"),
        (
            "unknown estimator",
            json!({"frames": [fist[0]], "estimator": "nearest"}),
            "unknown variant",
        ),
        (
            "unknown field",
            json!({"frames": [fist[0]], "rate": 75}),
            "unknown field",
        ),
    ];
    let cases = cases
        .into_iter()
        .map(|(what, body, needle)| (what, body.to_string(), needle))
        .collect();
    expect_refused(cases, || server.post(&path)).await;
    let resp = server
        .post("/v1/calibrations/nobody/estimate")
        .json(&json!({"frames": [fist[0]]}))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 404, "not_found").await;
}

/// The `not_found` error count in `/metrics` (0 before the first).
async fn not_found_errors(server: &TestServer) -> u64 {
    server
        .metric("handfit_errors_total{code=\"not_found\"}")
        .await
        .map_or(0, |v| v as u64)
}

#[tokio::test]
async fn operations_routes_and_metrics() {
    let server = TestServer::start();
    let health: Value = server
        .get("/healthz")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(health["status"], "ok");
    let ready: Value = server
        .get("/readyz")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(ready["status"], "ready");
    let not_found_before = not_found_errors(&server).await;
    let resp = server.get("/no/such/route").send().await.unwrap();
    expect_problem(resp, 404, "not_found").await;
    let resp = server
        .client
        .patch(server.http("/v1/base-persons"))
        .send()
        .await
        .unwrap();
    expect_problem(resp, 405, "method_not_allowed").await;

    let sessions: Value = server
        .admin(Method::GET, "/v1/sessions")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(
        sessions["live"].is_array() && sessions["recent"].is_array(),
        "{sessions}"
    );

    let text = server.metrics_text().await;
    for name in [
        "handfit_sessions_open",
        "handfit_frames_estimated_total",
        "handfit_estimate_latency_seconds_bucket",
        "process_resident_memory_bytes",
    ] {
        assert!(text.contains(name), "metrics lack {name}:\n{text}");
    }
    let not_found = format!(
        "handfit_errors_total{{code=\"not_found\"}} {}",
        not_found_before + 1
    );
    assert!(text.contains(&not_found), "{not_found} in\n{text}");
    let rss: f64 = text
        .lines()
        .find(|l| l.starts_with("process_resident_memory_bytes "))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(rss > 1e6, "resident memory {rss}");
}
