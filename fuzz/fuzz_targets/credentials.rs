//! Credentials as a client sends them: an `Authorization` header's bytes, the
//! `--client-tokens` entries (one a line), the drawn-token form check and a stream
//! ticket's text. Nothing panics; a bearer token is the header's own trimmed text;
//! configured clients are named, unique and never `admin`; and a ticket is accepted
//! only with its MAC: once, for its calibration, under its key, and refused when a
//! digit of the MAC changes. The corpus holds tickets issued by [`KEY`] for
//! [`CALIBRATION`], so the fuzzer starts past the parsing, at the MAC check.
#![no_main]
use handfit::service::auth::{Presented, configured_clients, drawn_form};
use handfit::service::tickets::Tickets;
use libfuzzer_sys::fuzz_target;

/// The admin token the corpus tickets were issued with.
const KEY: &str = handfit_fuzz::ADMIN;
/// The calibration the corpus tickets were issued for.
const CALIBRATION: &str = "fuzz-calibration";

fuzz_target!(|data: &[u8]| {
    match Presented::from_authorization(Some(data)) {
        Presented::Missing => panic!("a header present is never missing"),
        Presented::Malformed(why) => assert!(!why.is_empty()),
        Presented::Token(t) => {
            assert!(!t.is_empty() && t == t.trim(), "{t:?}");
            let text = std::str::from_utf8(data).expect("a token is text");
            assert!(text[..7].eq_ignore_ascii_case("bearer "), "{text:?}");
            assert_eq!(text[7..].trim(), t);
            let _ = drawn_form(t);
        }
    }

    let text = String::from_utf8_lossy(data);
    if drawn_form(&text) {
        assert!(text.len() == 67 && text.starts_with("hf_"), "{text:?}");
    }

    let entries: Vec<String> = text.split('\n').map(str::to_string).collect();
    if let Ok(clients) = configured_clients(&entries) {
        assert_eq!(clients.len(), entries.len());
        for (i, (name, token)) in clients.iter().enumerate() {
            assert!(!token.is_empty() && name != "admin", "{name:?}: {token:?}");
            assert!(
                (1..=64).contains(&name.len())
                    && name
                        .bytes()
                        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-'),
                "{name:?}"
            );
            assert!(
                clients[..i].iter().all(|(n, _)| n != name),
                "{name:?} twice"
            );
        }
    }

    // A fresh key's state per input, so every input can reach acceptance.
    let tickets = Tickets::new(KEY);
    if let Ok(principal) = tickets.redeem(CALIBRATION, &text) {
        assert!(tickets.redeem(CALIBRATION, &text).is_err(), "taken twice");
        let fresh = || Tickets::new(KEY);
        assert!(
            fresh().redeem("another", &text).is_err(),
            "another calibration"
        );
        assert!(
            Tickets::new("another key")
                .redeem(CALIBRATION, &text)
                .is_err(),
            "another key"
        );
        let (rest, last) = text.split_at(text.len() - 1);
        let changed = if last == "0" { "1" } else { "0" };
        assert!(
            fresh()
                .redeem(CALIBRATION, &format!("{rest}{changed}"))
                .is_err(),
            "a changed MAC"
        );
        let who = text.split('.').nth(2).expect("four parts");
        let json = hex::decode(who).expect("hex");
        assert_eq!(serde_json::to_vec(&principal).unwrap(), json);
    }
});
