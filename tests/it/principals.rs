//! Clients as principals over HTTP and WebSocket: a client sees, streams, estimates,
//! enrolls and deletes its own calibrations only (another's are 404 on every route,
//! by id and by list), the admin sees all; tokens are drawn, rotated and revoked, and
//! a revoked token is refused on its next request and its open stream closed with
//! 4001; the audit log records each change once, and refusals with their code;
//! `DELETE /v1/users/{user}` erases what the caller owns. Runs against an outside
//! server too (the clients it creates are deleted after).
use crate::common::{TestServer, answer, expect_problem, fixed_calibration, formula_fist, unique};
use futures_util::{SinkExt, StreamExt};
use reqwest::Method;
use serde_json::{Value, json};
use std::time::Duration;
use tokio_tungstenite::tungstenite::{self, Message, client::IntoClientRequest};

const WAIT: Duration = Duration::from_secs(10);

/// A new stored client: (id, token text, token id).
async fn new_client(server: &TestServer, name: &str) -> (String, String, String) {
    let res = server
        .admin(Method::POST, "/v1/clients")
        .json(&json!({ "name": name }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let body: Value = res.json().await.unwrap();
    let token = body["token"]["token"].as_str().unwrap().to_string();
    assert!(token.starts_with("hf_") && token.len() == 67, "{token}");
    assert_eq!(body["client"]["scope"], "client");
    assert_eq!(body["client"]["configured"], false);
    // The token is listed by id, never by its text nor its hash.
    let listed = server.get_json("/v1/clients").await.to_string();
    assert!(!listed.contains(&token), "{listed}");
    assert!(!listed.contains(&token[3..]), "{listed}");
    (
        body["client"]["id"].as_str().unwrap().to_string(),
        token,
        body["token"]["id"].as_str().unwrap().to_string(),
    )
}

async fn delete_client(server: &TestServer, id: &str) {
    let res = server
        .admin(Method::DELETE, &format!("/v1/clients/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 204, "{}", res.text().await.unwrap());
}

/// A calibration of `user` made with `token`, fixed to the base person `base`.
async fn calibrate(server: &TestServer, token: &str, user: &str, base: &str) -> String {
    let res = server
        .post("/v1/calibrations")
        .bearer_auth(token)
        .json(&json!({ "user": user, "fist": formula_fist(18.0), "mode": { "fixed": base } }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let body: Value = res.json().await.unwrap();
    body["id"].as_str().unwrap().to_string()
}

async fn list_ids(server: &TestServer, token: &str, query: &str) -> Vec<String> {
    let res = server
        .get(&format!("/v1/calibrations?limit=1000{query}"))
        .bearer_auth(token)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    let body: Value = res.json().await.unwrap();
    body["calibrations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap().to_string())
        .collect()
}

/// Opens a calibration's stream with a bearer token; the HTTP status when refused.
async fn open_stream(server: &TestServer, id: &str, token: &str) -> Result<crate::common::Ws, u16> {
    let mut req = server
        .ws_url(&format!("/v1/calibrations/{id}/stream"))
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    match tokio_tungstenite::connect_async(req).await {
        Ok((ws, _)) => Ok(ws),
        Err(tungstenite::Error::Http(resp)) => Err(resp.status().as_u16()),
        Err(e) => panic!("unexpected connect error: {e}"),
    }
}

async fn close_code(ws: &mut crate::common::Ws) -> u16 {
    loop {
        match tokio::time::timeout(WAIT, ws.next())
            .await
            .expect("a close frame in time")
        {
            Some(Ok(Message::Close(Some(f)))) => return u16::from(f.code),
            Some(Ok(Message::Close(None))) => panic!("close frame without a code"),
            Some(Ok(_)) => continue,
            Some(Err(e)) => panic!("connection failed before a close frame: {e}"),
            None => panic!("connection ended without a close frame"),
        }
    }
}

fn frame() -> Message {
    Message::text(json!({ "seq": 1, "s": [40.0, 50.0, 60.0, 70.0, 80.0] }).to_string())
}

async fn audit(server: &TestServer, query: &str) -> Vec<Value> {
    let body = server.get_json(&format!("/v1/audit?{query}")).await;
    body["entries"].as_array().unwrap().clone()
}

#[tokio::test]
async fn a_client_cannot_reach_another_clients_calibrations_on_any_route() {
    let server = TestServer::start();
    let (a_id, a, _) = new_client(&server, &unique("client-a")).await;
    let (b_id, b, _) = new_client(&server, &unique("client-b")).await;
    let (_, created) = fixed_calibration(&server, 18.0).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let (user_a, user_b) = (unique("user-a"), unique("user-b"));
    let cal_a = calibrate(&server, &a, &user_a, &base).await;
    let cal_b = calibrate(&server, &b, &user_b, &base).await;

    // By id: 404, as for an id that does not exist, on every route.
    let by_a =
        |m: Method, path: String| server.client.request(m, server.http(&path)).bearer_auth(&a);
    let refused = [
        by_a(Method::GET, format!("/v1/calibrations/{cal_b}")),
        by_a(Method::DELETE, format!("/v1/calibrations/{cal_b}")),
        by_a(Method::POST, format!("/v1/calibrations/{cal_b}/estimate"))
            .json(&json!({ "frames": [[40.0, 50.0, 60.0, 70.0, 80.0]] })),
        by_a(
            Method::POST,
            format!("/v1/calibrations/{cal_b}/stream-tickets"),
        ),
        by_a(Method::POST, format!("/v1/calibrations/{cal_b}/enrollment")).json(&json!({
            "trials": [{ "motion": "grasp", "frames": [[40.0, 50.0, 60.0, 70.0, 80.0]] }]
        })),
    ];
    for req in refused {
        let p = expect_problem(req.send().await.unwrap(), 404, "not_found").await;
        assert!(p["detail"].as_str().unwrap().contains(&cal_b), "{p}");
    }
    assert_eq!(open_stream(&server, &cal_b, &a).await.err(), Some(404));
    // What a missing id answers is the same.
    let missing = expect_problem(
        by_a(Method::GET, "/v1/calibrations/no-such-id".into())
            .send()
            .await
            .unwrap(),
        404,
        "not_found",
    )
    .await;
    assert_eq!(
        missing["detail"],
        json!("no calibration with id no-such-id")
    );

    // By list: each sees its own only, with or without the user filter.
    let seen_a = list_ids(&server, &a, "").await;
    assert!(
        seen_a.contains(&cal_a) && !seen_a.contains(&cal_b),
        "{seen_a:?}"
    );
    assert!(
        list_ids(&server, &a, &format!("&user={user_b}"))
            .await
            .is_empty()
    );
    let seen_b = list_ids(&server, &b, "").await;
    assert!(
        seen_b.contains(&cal_b) && !seen_b.contains(&cal_a),
        "{seen_b:?}"
    );
    // The admin sees both, and the owners.
    let all = server.get_json("/v1/calibrations?limit=1000").await;
    let owner = |id: &str| {
        all["calibrations"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["id"] == id)
            .map(|c| c["owner"].clone())
    };
    assert_eq!(owner(&cal_a), Some(json!(a_id)));
    assert_eq!(owner(&cal_b), Some(json!(b_id)));

    // The owner can do all of it: stream included.
    let mut ws = open_stream(&server, &cal_b, &b).await.expect("own stream");
    ws.send(frame()).await.unwrap();
    assert!(answer(&mut ws).await["angles"].is_array());
    ws.close(None).await.unwrap();
    // A ticket issued to B opens B's stream.
    let res = server
        .post(&format!("/v1/calibrations/{cal_b}/stream-tickets"))
        .bearer_auth(&b)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201);
    let ticket: Value = res.json().await.unwrap();
    let url = server.ws_url(&format!(
        "/v1/calibrations/{cal_b}/stream?ticket={}",
        ticket["ticket"].as_str().unwrap()
    ));
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    ws.send(frame()).await.unwrap();
    assert!(answer(&mut ws).await["angles"].is_array());
    ws.close(None).await.unwrap();

    // Without a token, now that clients exist: 401.
    let res = reqwest::get(server.http("/v1/calibrations")).await.unwrap();
    expect_problem(res, 401, "unauthorized").await;

    // The audit log: A's create, with who and from where; A's refused delete of B's.
    let entries = audit(&server, &format!("object={cal_a}")).await;
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(entries[0]["action"], "calibration.create");
    assert_eq!(entries[0]["principal"], json!(a_id));
    assert_eq!(entries[0]["outcome"], "ok");
    let address = entries[0]["address"].as_str().unwrap();
    assert!(address.parse::<std::net::IpAddr>().is_ok(), "{address}");
    let entries = audit(
        &server,
        &format!("object={cal_b}&action=calibration.delete"),
    )
    .await;
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(
        (&entries[0]["principal"], &entries[0]["outcome"]),
        (&json!(a_id), &json!("not_found"))
    );

    // Erasing B's user: A erases nothing of B's; B erases its calibration and its
    // sessions' records.
    let erase = |token: &str| {
        server
            .client
            .delete(server.http(&format!("/v1/users/{user_b}")))
            .bearer_auth(token)
    };
    let res = erase(&a).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let none: Value = res.json().await.unwrap();
    assert_eq!(none["calibrations"], json!([]));
    let res = erase(&b).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let erased: Value = res.json().await.unwrap();
    assert_eq!(erased["calibrations"], json!([cal_b]));
    let res = server
        .get(&format!("/v1/calibrations/{cal_b}"))
        .bearer_auth(&server.admin_token)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 404);
    let entries = audit(&server, &format!("object={user_b}&action=user.erase")).await;
    assert_eq!(entries.len(), 2, "{entries:?}");
    assert_eq!(entries[0]["detail"]["calibrations"], json!([cal_b]));
    // A is untouched.
    assert!(list_ids(&server, &a, "").await.contains(&cal_a));

    delete_client(&server, &a_id).await;
    delete_client(&server, &b_id).await;
}

#[tokio::test]
async fn revoked_tokens_are_refused_and_their_streams_closed_rotated_ones_work() {
    let server = TestServer::start();
    let (id, first, first_id) = new_client(&server, &unique("rotating")).await;
    let (_, created) = fixed_calibration(&server, 18.5).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let cal = calibrate(&server, &first, &unique("u"), &base).await;

    // Rotation: a second token, both good.
    let res = server
        .admin(Method::POST, &format!("/v1/clients/{id}/tokens"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201);
    let second: Value = res.json().await.unwrap();
    let second = second["token"].as_str().unwrap().to_string();
    for t in [&first, &second] {
        assert!(list_ids(&server, t, "").await.contains(&cal));
    }

    // A stream on the first token, then the first token revoked.
    let mut ws = open_stream(&server, &cal, &first).await.unwrap();
    ws.send(frame()).await.unwrap();
    answer(&mut ws).await;
    let res = server
        .admin(
            Method::DELETE,
            &format!("/v1/clients/{id}/tokens/{first_id}"),
        )
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 204);
    assert_eq!(close_code(&mut ws).await, 4001);
    let res = server
        .get("/v1/calibrations")
        .bearer_auth(&first)
        .send()
        .await
        .unwrap();
    expect_problem(res, 403, "forbidden").await;
    assert_eq!(open_stream(&server, &cal, &first).await.err(), Some(403));
    // The rotated one still works, and owns the same calibrations.
    assert!(list_ids(&server, &second, "").await.contains(&cal));
    let client = server.get_json(&format!("/v1/clients/{id}")).await;
    let tokens = client["tokens"].as_array().unwrap();
    assert_eq!(tokens.len(), 2);
    assert!(tokens[0]["revoked_at"].is_string() && tokens[1].get("revoked_at").is_none());

    // Deleting the client revokes the rest.
    delete_client(&server, &id).await;
    let res = server
        .get("/v1/calibrations")
        .bearer_auth(&second)
        .send()
        .await
        .unwrap();
    expect_problem(res, 403, "forbidden").await;
    let actions: Vec<String> = audit(&server, "limit=20")
        .await
        .iter()
        .filter(|e| e["outcome"] == "ok")
        .map(|e| e["action"].as_str().unwrap().to_string())
        .collect();
    for a in [
        "client.delete",
        "token.revoke",
        "token.create",
        "client.create",
    ] {
        assert!(actions.iter().any(|x| x == a), "{a} in {actions:?}");
    }
}

#[tokio::test]
async fn configured_client_tokens_are_principals_of_their_own() {
    let Some(server) = TestServer::start_local_only(
        "starts with --client-tokens",
        &[
            "--no-default-profiles",
            "--client-tokens",
            "tok-one,bob:tok-bob",
        ],
        &[],
    ) else {
        return;
    };
    let (_, created) = fixed_calibration(&server, 19.0).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let cal = calibrate(&server, "tok-one", "u1", &base).await;
    let res = server
        .get(&format!("/v1/calibrations/{cal}"))
        .bearer_auth("tok-bob")
        .send()
        .await
        .unwrap();
    expect_problem(res, 404, "not_found").await;
    assert!(list_ids(&server, "tok-bob", "").await.is_empty());
    assert_eq!(list_ids(&server, "tok-one", "").await, vec![cal.clone()]);
    let all = server.get_json(&format!("/v1/calibrations/{cal}")).await;
    assert_eq!(all["id"], json!(cal));
    let clients = server.get_json("/v1/clients").await;
    let ids: Vec<&str> = clients["clients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["config:admin", "config:client-1", "config:bob"]);
    let res = server
        .admin(Method::POST, "/v1/clients/config:bob/tokens")
        .send()
        .await
        .unwrap();
    expect_problem(res, 409, "conflict").await;
    // A stored client may not take a configured name.
    let res = server
        .admin(Method::POST, "/v1/clients")
        .json(&json!({ "name": "bob" }))
        .send()
        .await
        .unwrap();
    expect_problem(res, 409, "conflict").await;
}

/// `DELETE /v1/users/{user}` on `server` with `token`, asserting `200`.
async fn erase_user(server: &TestServer, token: &str, user: &str) {
    let res = server
        .client
        .delete(server.http(&format!("/v1/users/{user}")))
        .bearer_auth(token)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
}

/// The server's `handfit_session_records_discarded_total`.
async fn records_discarded(server: &TestServer) -> u64 {
    server
        .metric("handfit_session_records_discarded_total")
        .await
        .expect("the discarded records' counter") as u64
}

#[tokio::test]
async fn an_erased_users_stream_closes_with_4004_and_leaves_no_record() {
    let server = TestServer::start();
    let (id, token, _) = new_client(&server, &unique("eraser")).await;
    let (_, created) = fixed_calibration(&server, 18.5).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let user = unique("erased");
    let cal = calibrate(&server, &token, &user, &base).await;
    let mut ws = open_stream(&server, &cal, &token).await.unwrap();
    ws.send(frame()).await.unwrap();
    answer(&mut ws).await;

    let before = records_discarded(&server).await;
    erase_user(&server, &token, &user).await;
    assert_eq!(close_code(&mut ws).await, 4004);
    // The session ended after its calibration was erased: its record is not stored
    // (it would be the erased user's data again), and the server counts it so.
    let deadline = std::time::Instant::now() + 6 * WAIT;
    while records_discarded(&server).await <= before {
        assert!(
            std::time::Instant::now() < deadline,
            "the erased session's record was not discarded"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let sessions = server.get_json("/v1/sessions?limit=1000").await;
    for s in sessions["recent"].as_array().unwrap() {
        assert_ne!(s["calibration_id"], json!(cal), "{s}");
    }
    delete_client(&server, &id).await;
}

#[tokio::test]
async fn an_erasure_on_one_server_closes_the_users_streams_on_another() {
    let Some(a) =
        TestServer::start_local_only("a second server on the same database file", &[], &[])
    else {
        return;
    };
    let b = a.sharing_database(&[]);
    let (id, token, _) = new_client(&a, &unique("eraser")).await;
    let (_, created) = fixed_calibration(&a, 18.5).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let user = unique("erased");
    let cal = calibrate(&a, &token, &user, &base).await;
    // Another user's stream on b, which the erasure leaves alone.
    let other = calibrate(&a, &token, &unique("kept"), &base).await;
    let mut erased_ws = open_stream(&b, &cal, &token).await.unwrap();
    let mut kept_ws = open_stream(&b, &other, &token).await.unwrap();
    for ws in [&mut erased_ws, &mut kept_ws] {
        ws.send(frame()).await.unwrap();
        answer(ws).await;
    }

    erase_user(&a, &token, &user).await;
    // b learns of it at its next poll of the store (every 500 ms).
    assert_eq!(close_code(&mut erased_ws).await, 4004);
    kept_ws.send(frame()).await.unwrap();
    answer(&mut kept_ws).await;
    kept_ws.close(None).await.unwrap();
    delete_client(&a, &id).await;
}

#[tokio::test]
async fn the_admin_makes_a_calibration_for_a_client_and_only_the_admin_may() {
    let server = TestServer::start();
    let (a_id, a, _) = new_client(&server, &unique("owner-a")).await;
    let (b_id, b, _) = new_client(&server, &unique("owner-b")).await;
    let (_, created) = fixed_calibration(&server, 18.5).await;
    let base = created["base_persons"][0]["id"]
        .as_str()
        .unwrap()
        .to_string();
    let body = |owner: &str| json!({ "user": unique("for-b"), "fist": formula_fist(18.0), "mode": { "fixed": base }, "owner": owner });
    let post = |token: &str, body: Value| {
        server
            .post("/v1/calibrations")
            .bearer_auth(token)
            .json(&body)
            .send()
    };

    // Made by the admin for B: B's to see and stream, not A's.
    let res = post(&server.admin_token, body(&b_id)).await.unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let made: Value = res.json().await.unwrap();
    let cal = made["id"].as_str().unwrap().to_string();
    assert_eq!(made["owner"], json!(b_id));
    assert!(list_ids(&server, &b, "").await.contains(&cal));
    assert!(!list_ids(&server, &a, "").await.contains(&cal));
    let mut ws = open_stream(&server, &cal, &b).await.unwrap();
    ws.send(frame()).await.unwrap();
    answer(&mut ws).await;
    ws.close(None).await.unwrap();
    assert_eq!(open_stream(&server, &cal, &a).await.err(), Some(404));
    let entries = audit(&server, &format!("object={cal}")).await;
    assert_eq!(entries[0]["detail"]["owner"], json!(b_id), "{entries:?}");

    // A client may name itself, and no other.
    let res = post(&a, body(&a_id)).await.unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let res = post(&a, body(&b_id)).await.unwrap();
    let p = expect_problem(res, 403, "forbidden").await;
    assert!(
        p["detail"].as_str().unwrap().contains("only the admin"),
        "{p}"
    );
    // An owner that is no client, or a deleted one, is named.
    delete_client(&server, &a_id).await;
    for gone in ["no-such-client", a_id.as_str()] {
        let res = post(&server.admin_token, body(gone)).await.unwrap();
        let p = expect_problem(res, 400, "invalid_input").await;
        assert!(
            p["detail"]
                .as_str()
                .unwrap()
                .contains(&format!("owner: no client with id {gone}")),
            "{p}"
        );
    }
    delete_client(&server, &b_id).await;
}
