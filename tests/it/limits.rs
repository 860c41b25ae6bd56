//! Per-client rate limits over the real binary, with limits so small (a rate of one per
//! 1000 s) that nothing a test does comes back while it runs: a client past its burst
//! of model fits or estimated frames gets 429 `rate_limited` with `Retry-After`, before
//! its body is read and after its credential is checked; another client, the admin
//! included, keeps its own allowance; without a token (the open mode) the client is
//! its address; the retry of a keyed write whose answer is stored costs nothing.

use crate::common::{
    TestServer, expect_problem, formula_fist, formula_profile, formula_recording, unique,
};
use reqwest::Method;
use serde_json::{Value, json};

/// The `Retry-After` of a 429 as whole seconds, checked against the limit's rate: at a
/// rate of one per 1000 s the wait is at least 1 s and at most 1000 s.
fn retry_after(resp: &reqwest::Response) -> u64 {
    let v = resp
        .headers()
        .get("retry-after")
        .expect("a 429 carries Retry-After")
        .to_str()
        .unwrap();
    let s: u64 = v.parse().unwrap_or_else(|_| panic!("whole seconds: {v:?}"));
    assert!((1..=1000).contains(&s), "Retry-After {s}");
    s
}

/// Asserts a 429 `rate_limited` whose detail names `what`.
async fn expect_limited(resp: reqwest::Response, what: &str) {
    retry_after(&resp);
    let p = expect_problem(resp, 429, "rate_limited").await;
    let detail = p["detail"].as_str().unwrap();
    assert!(detail.contains(what), "{detail}");
    assert!(detail.contains("burst"), "{detail}");
}

/// The hand size of the tests' one base person and of their users' fists, cm.
const H: f64 = 17.0;

/// A server with these client tokens, a fit rate of one per 1000 s and this burst, and
/// its one base person (added by the admin, a fit of the admin's); with a calibration
/// request on that base person. `None` where the tests cannot start a server of their
/// own (the test then says it skips). Also gives the base person's id.
async fn server_with_fit_limits(tokens: &str, burst: &str) -> Option<(TestServer, String, Value)> {
    let server = TestServer::start_local_only(
        "sets --fit-rate, --fit-burst and client tokens",
        &[
            "--no-default-profiles",
            "--client-tokens",
            tokens,
            "--fit-rate",
            "0.001",
            "--fit-burst",
            burst,
        ],
        &[],
    )?;
    let base = server
        .add_base_person(&json!({ "recording": formula_recording(&unique("limits-base"), H) }))
        .await
        .0;
    let body =
        json!({ "user": unique("limited"), "fist": formula_fist(H), "mode": { "fixed": base } });
    Some((server, base, body))
}

async fn create(server: &TestServer, token: &str, body: &Value) -> reqwest::Response {
    server
        .post("/v1/calibrations")
        .bearer_auth(token)
        .json(body)
        .send()
        .await
        .unwrap()
}

#[tokio::test]
async fn model_fits_are_limited_per_client_token() {
    // The admin's first fit: the base person.
    let Some((server, base, body)) = server_with_fit_limits("tok-a,tok-b", "2").await else {
        return;
    };

    // Client a: its burst of two, then 429.
    let mut made = Vec::new();
    for _ in 0..2 {
        let resp = create(&server, "tok-a", &body).await;
        assert_eq!(resp.status(), 201);
        let c: Value = resp.json().await.unwrap();
        made.push(c["id"].as_str().unwrap().to_string());
    }
    expect_limited(create(&server, "tok-a", &body).await, "model fits").await;
    // Enrollment is a fit too, and is refused before its body is read: an empty body
    // would be a 400.
    let resp = server
        .post(&format!("/v1/calibrations/{}/enrollment", made[0]))
        .bearer_auth("tok-a")
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    expect_limited(resp, "model fits").await;
    // A credential that is refused is answered as such, not counted.
    let resp = create(&server, "tok-c", &body).await;
    expect_problem(resp, 403, "forbidden").await;
    let resp = server
        .post("/v1/calibrations")
        .json(&body)
        .send()
        .await
        .unwrap();
    expect_problem(resp, 401, "unauthorized").await;

    // Client b is not limited by a.
    for _ in 0..2 {
        assert_eq!(create(&server, "tok-b", &body).await.status(), 201);
    }
    expect_limited(create(&server, "tok-b", &body).await, "model fits").await;

    // The admin has its own allowance, which base-person uploads take from: one is
    // left after the first upload.
    let [h2, h3] = server.free_hand_sizes([19.0, 21.0]).await;
    server.add_formula_profile(&unique("second"), h2).await;
    let resp = server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": formula_profile(&unique("third"), h3) }))
        .send()
        .await
        .unwrap();
    expect_limited(resp, "model fits").await;
    let resp = server
        .admin(Method::PUT, &format!("/v1/base-persons/{base}"))
        .json(&json!({ "profile": formula_profile(&unique("again"), H) }))
        .send()
        .await
        .unwrap();
    expect_limited(resp, "model fits").await;
    // Reads are never limited.
    for _ in 0..5 {
        let resp = server
            .get(&format!("/v1/calibrations/{}", made[1]))
            .bearer_auth("tok-a")
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200);
    }
    // Refusals are counted by code.
    let metrics = server.metrics_text().await;
    assert!(
        metrics
            .lines()
            .any(|l| l == "handfit_errors_total{code=\"rate_limited\"} 5"),
        "{metrics}"
    );
}

#[tokio::test]
async fn a_retry_of_a_stored_write_costs_no_fit() {
    let Some((server, _, body)) = server_with_fit_limits("tok-a", "1").await else {
        return;
    };
    let keyed = |key: &str, body: &Value| {
        server
            .post("/v1/calibrations")
            .bearer_auth("tok-a")
            .header("Idempotency-Key", key)
            .json(body)
    };
    let key = unique("retried-key");
    // The client's one fit: a keyed write.
    let first = keyed(&key, &body).send().await.unwrap();
    assert_eq!(first.status(), 201);
    let first: Value = first.json().await.unwrap();
    // Its retries, as after a lost answer: the stored answer, not a 429.
    for _ in 0..3 {
        let again = keyed(&key, &body).send().await.unwrap();
        assert_eq!(again.status(), 201);
        assert_eq!(again.headers()["idempotent-replayed"], "true");
        assert_eq!(again.json::<Value>().await.unwrap(), first);
    }
    // The burst is still spent: a new write, keyed or not, is refused.
    expect_limited(
        keyed(&unique("another-key"), &body).send().await.unwrap(),
        "model fits",
    )
    .await;
    expect_limited(create(&server, "tok-a", &body).await, "model fits").await;
    // The key with another body is refused for that, at no cost either.
    let mut other = body.clone();
    other["user"] = json!(unique("other-user"));
    let resp = keyed(&key, &other).send().await.unwrap();
    let p = expect_problem(resp, 422, "unprocessable_input").await;
    assert!(
        p["detail"].as_str().unwrap().contains("another request"),
        "{p}"
    );
}

#[tokio::test]
async fn estimated_frames_are_counted_by_frame() {
    let Some(server) = TestServer::start_local_only(
        "sets --estimate-rate and --estimate-burst",
        &[
            "--no-default-profiles",
            "--estimate-rate",
            "0.001",
            "--estimate-burst",
            "3",
        ],
        &[],
    ) else {
        return;
    };
    let (id, _) = crate::common::fixed_calibration(&server, 17.0).await;
    let path = format!("/v1/calibrations/{id}/estimate");
    let frames = |n: usize| json!({ "frames": vec![[20.0, 25.0, 30.0, 35.0, 40.0]; n] });
    let estimate = |token: Option<&'static str>, n: usize| {
        let req = server.post(&path).json(&frames(n));
        match token {
            Some(t) => req.bearer_auth(t),
            None => req,
        }
    };
    // Without a token (the open mode) the client is its address, 127.0.0.1.
    assert_eq!(estimate(None, 2).send().await.unwrap().status(), 200);
    // One frame left: two are refused, with the time the second comes back.
    expect_limited(estimate(None, 2).send().await.unwrap(), "estimated frames").await;
    // A made-up token is refused for what it is, and costs nothing.
    expect_problem(
        estimate(Some("made-up"), 2).send().await.unwrap(),
        403,
        "forbidden",
    )
    .await;
    // More than the whole burst can never pass: 400, saying to send them in parts.
    let p = expect_problem(
        estimate(None, 4).send().await.unwrap(),
        400,
        "invalid_input",
    )
    .await;
    assert!(
        p["detail"].as_str().unwrap().contains("send them in parts"),
        "{p}"
    );
    assert_eq!(estimate(None, 1).send().await.unwrap().status(), 200);
    expect_limited(estimate(None, 1).send().await.unwrap(), "estimated frames").await;
    // The admin token is a client of its own.
    let resp = server
        .admin(Method::POST, &path)
        .json(&frames(3))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
}
