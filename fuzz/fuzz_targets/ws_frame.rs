//! Streamed text frames: the protocol parser and the session that answers them (bands,
//! normalization, estimation). Every frame gets exactly one answer that parses as a
//! server frame, and an estimate holds finite numbers only.
#![no_main]
use handfit::ws::machine::{Outcome, Session};
use handfit::ws::protocol::{ServerFrame, parse_client};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The socket refuses non-UTF-8 text with close 1007 before it is parsed.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = parse_client(text);
    let app = handfit_fuzz::app();
    let mut session = Session::new(app.calibration.clone());
    // Each line one frame, so a corpus entry can be a short session.
    for frame in text.split('\n') {
        let outcome = session.on_text(frame);
        let out: ServerFrame = serde_json::from_str(session.output())
            .unwrap_or_else(|e| panic!("answer does not parse: {e}: {}", session.output()));
        if matches!(outcome, Outcome::Estimated) {
            let angles = out.angles.expect("an estimate has angles");
            assert!(angles.iter().flatten().all(|a| a.is_finite()));
        }
    }
});
