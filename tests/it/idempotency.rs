//! Writes a client can retry: a write sent again with its `Idempotency-Key` and the
//! same request is answered as the first time (marked `Idempotent-Replayed`) and done
//! once, by another server on the same database and after a crash too; the same key
//! with another request is 422; keys are each principal's own; a bad key is 400.
use crate::common::{
    TestServer, expect_problem, fixed_calibration, formula_fist, formula_profile, unique,
};
use reqwest::Method;
use serde_json::{Value, json};

const REPLAYED: &str = "idempotent-replayed";

async fn send(req: reqwest::RequestBuilder) -> (u16, Option<String>, bool, Value) {
    let res = req.send().await.unwrap();
    let status = res.status().as_u16();
    let location = res
        .headers()
        .get("location")
        .map(|v| v.to_str().unwrap().to_string());
    let replayed = res.headers().get(REPLAYED).is_some_and(|v| v == "true");
    let body = res.json().await.unwrap();
    (status, location, replayed, body)
}

fn calibrate(server: &TestServer, key: &str, user: &str, base: &str) -> reqwest::RequestBuilder {
    server
        .admin(Method::POST, "/v1/calibrations")
        .header("Idempotency-Key", key)
        .json(&json!({ "user": user, "fist": formula_fist(18.0), "mode": { "fixed": base } }))
}

async fn calibrations_of(server: &TestServer, user: &str) -> usize {
    server
        .get_json(&format!("/v1/calibrations?user={user}"))
        .await["calibrations"]
        .as_array()
        .unwrap()
        .len()
}

#[tokio::test]
async fn a_retried_calibration_is_answered_as_the_first_and_stored_once() {
    let server = TestServer::start();
    let (_, created) = fixed_calibration(&server, 18.0).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let (key, user) = (unique("key-cal"), unique("retried"));

    let (s1, l1, r1, first) = send(calibrate(&server, &key, &user, &base)).await;
    assert_eq!((s1, r1), (201, false), "{first}");
    let (s2, l2, r2, again) = send(calibrate(&server, &key, &user, &base)).await;
    assert_eq!((s2, r2), (201, true), "{again}");
    assert_eq!(l1, l2);
    // The same answer to the last digit, and one calibration.
    assert_eq!(first, again);
    assert_eq!(calibrations_of(&server, &user).await, 1);

    // The same key with another body: refused, nothing stored.
    let other = server
        .admin(Method::POST, "/v1/calibrations")
        .header("Idempotency-Key", &key)
        .json(&json!({ "user": user, "fist": formula_fist(18.5), "mode": { "fixed": base } }));
    let p = expect_problem(other.send().await.unwrap(), 422, "unprocessable_input").await;
    assert!(
        p["detail"].as_str().unwrap().contains("another request"),
        "{p}"
    );
    assert_eq!(calibrations_of(&server, &user).await, 1);

    // Two at once with a new key: one stored, both answered with it.
    let key2 = unique("key-race");
    let (a, b) = tokio::join!(
        send(calibrate(&server, &key2, &user, &base)),
        send(calibrate(&server, &key2, &user, &base))
    );
    assert_eq!((a.0, b.0), (201, 201), "{} {}", a.3, b.3);
    assert_eq!(a.3["id"], b.3["id"]);
    assert_eq!(calibrations_of(&server, &user).await, 2);

    // Without a key, every request is its own.
    let plain = || {
        server
            .admin(Method::POST, "/v1/calibrations")
            .json(&json!({ "user": user, "fist": formula_fist(18.0), "mode": { "fixed": base } }))
    };
    assert_eq!(send(plain()).await.0, 201);
    assert_eq!(send(plain()).await.0, 201);
    assert_eq!(calibrations_of(&server, &user).await, 4);

    // Keys that are not keys.
    for bad in ["", "a key with spaces", &"k".repeat(256)] {
        let req = calibrate(&server, bad, &user, &base);
        expect_problem(req.send().await.unwrap(), 400, "invalid_input").await;
    }
}

#[tokio::test]
async fn retried_base_persons_tokens_and_enrollments_are_done_once() {
    let server = TestServer::start();
    let [h] = server.free_hand_sizes([21.0]).await;
    let name = unique("retried-base");
    let upload = |key: &str| {
        server
            .admin(Method::POST, "/v1/base-persons")
            .header("Idempotency-Key", key)
            .json(&json!({ "profile": formula_profile(&name, h) }))
    };
    let key = unique("key-base");
    let (s1, _, _, first) = send(upload(&key)).await;
    assert_eq!(s1, 201, "{first}");
    // Without the key the same upload is a duplicate (409); with it, the first answer.
    let (s2, _, r2, again) = send(upload(&key)).await;
    assert_eq!((s2, r2), (201, true));
    assert_eq!(first, again);

    // A token drawn with a key: the same token again, and it works.
    let res = server
        .admin(Method::POST, "/v1/clients")
        .json(&json!({ "name": unique("retried-client") }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201);
    let client: Value = res.json().await.unwrap();
    let client_id = client["client"]["id"].as_str().unwrap().to_string();
    let draw = |key: &str| {
        server
            .admin(Method::POST, &format!("/v1/clients/{client_id}/tokens"))
            .header("Idempotency-Key", key)
    };
    let key = unique("key-token");
    let (_, _, _, t1) = send(draw(&key)).await;
    let (_, _, r2, t2) = send(draw(&key)).await;
    assert!(r2);
    assert_eq!(t1, t2);
    let detail = server.get_json(&format!("/v1/clients/{client_id}")).await;
    assert_eq!(detail["tokens"].as_array().unwrap().len(), 2, "{detail}");
    let res = server
        .get("/v1/calibrations")
        .bearer_auth(t2["token"].as_str().unwrap())
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    // Another principal's key of the same text is another key: a client's create with
    // the admin's key is its own request.
    let (_, created) = fixed_calibration(&server, 18.0).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let user = unique("keyed-by-two");
    let shared = unique("key-shared");
    let (sa, _, ra, _) = send(calibrate(&server, &shared, &user, &base)).await;
    let by_client = server
        .post("/v1/calibrations")
        .bearer_auth(t1["token"].as_str().unwrap())
        .header("Idempotency-Key", &shared)
        .json(&json!({ "user": user, "fist": formula_fist(18.0), "mode": { "fixed": base } }));
    let (sb, _, rb, _) = send(by_client).await;
    assert_eq!((sa, ra, sb, rb), (201, false, 201, false));

    // An enrollment retried: its trials are counted once.
    let trial = json!({ "trials": [ { "motion": "grasp", "frames": (0..30)
        .map(|i| { let a = 3.0 * i as f64; [a, a, a, a, a] })
        .collect::<Vec<_>>() } ] });
    let cal = created["id"].as_str().unwrap();
    let motions = &created["model"]["motions"];
    let motion = motions.as_object().unwrap().keys().next().unwrap().clone();
    let mut trial = trial;
    trial["trials"][0]["motion"] = json!(motion);
    let enroll = |key: &str| {
        server
            .admin(Method::POST, &format!("/v1/calibrations/{cal}/enrollment"))
            .header("Idempotency-Key", key)
            .json(&trial)
    };
    let key = unique("key-enroll");
    let (s1, _, _, e1) = send(enroll(&key)).await;
    if s1 == 200 {
        let (s2, _, r2, e2) = send(enroll(&key)).await;
        assert_eq!((s2, r2), (200, true));
        assert_eq!(e1, e2);
        let now = server.get_json(&format!("/v1/calibrations/{cal}")).await;
        assert_eq!(now["model"], e1["model"], "enrolled once");
    } else {
        // The model could not take the trial: the refusal is not stored, a retry is
        // refused again the same way.
        assert_eq!(s1, 422, "{e1}");
        assert_eq!(send(enroll(&key)).await.0, 422);
    }
    let res = server
        .admin(Method::DELETE, &format!("/v1/clients/{client_id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 204);
}

#[tokio::test]
async fn another_server_and_a_restarted_one_answer_a_retry_as_the_first() {
    let Some(mut a) = TestServer::start_local_only(
        "kills and shares a database file",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let b = a.sharing_database(&["--no-default-profiles"]);
    let (_, created) = fixed_calibration(&a, 18.0).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let key = unique("key-replica");
    let (s1, _, _, first) = send(calibrate(&a, &key, "replicated", &base)).await;
    assert_eq!(s1, 201);
    let (s2, _, r2, on_b) = send(calibrate(&b, &key, "replicated", &base)).await;
    assert_eq!((s2, r2), (201, true));
    assert_eq!(first, on_b);
    a.kill();
    a.restart();
    let (s3, _, r3, after) = send(calibrate(&a, &key, "replicated", &base)).await;
    assert_eq!((s3, r3), (201, true));
    assert_eq!(first, after);
    assert_eq!(calibrations_of(&a, "replicated").await, 1);
}
