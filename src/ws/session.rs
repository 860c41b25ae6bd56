//! The per-session state machine: one calibration's shared model, the chosen estimator,
//! counters and the last sequence number. No socket and no async: it turns one client
//! text frame into one server text frame, and is tested directly.
//!
//! Sequence numbers: every frame is answered, in arrival order, with its own `seq`
//! echoed. A `seq` that is not greater than the highest seen so far (repeated or going
//! backwards) is answered like any other and counted in [`Session::out_of_order`]; the
//! server neither reorders nor drops frames, since the client knows best what a
//! reconnect or a replay means.
use super::protocol::{self, ClientMessage, EstimateOut, FrameError};
use crate::estimation::EstimatorKind;
use crate::store::LoadedCalibration;
use std::sync::Arc;

/// What one client text frame produced; the text is in [`Session::output`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A frame was estimated.
    Estimated,
    /// A config message was applied and acknowledged.
    Configured,
    /// The frame was refused with an error frame, with this code.
    Refused(&'static str),
}

pub struct Session {
    calibration: Arc<LoadedCalibration>,
    estimator: EstimatorKind,
    frames: u64,
    errors: u64,
    out_of_order: u64,
    last_seq: Option<u64>,
    /// The last answer, reused from frame to frame.
    out: Vec<u8>,
}

impl Session {
    pub fn new(calibration: Arc<LoadedCalibration>, estimator: EstimatorKind) -> Session {
        Session {
            calibration,
            estimator,
            frames: 0,
            errors: 0,
            out_of_order: 0,
            last_seq: None,
            out: Vec::with_capacity(512),
        }
    }

    /// Handles one client text frame; the answer is then in [`Session::output`].
    pub fn on_text(&mut self, text: &str) -> Outcome {
        match protocol::parse_client(text) {
            Ok(ClientMessage::Config { estimator }) => {
                self.estimator = estimator;
                protocol::write_config(&mut self.out, estimator);
                Outcome::Configured
            }
            Ok(ClientMessage::Frame(f)) => {
                self.note_seq(f.seq);
                match self.estimate(&f) {
                    Ok(()) => {
                        self.frames += 1;
                        Outcome::Estimated
                    }
                    Err(e) => self.refuse(&e),
                }
            }
            Err(e) => self.refuse(&e),
        }
    }

    /// Binary messages carry nothing this protocol knows: refused, the session goes on.
    pub fn on_binary(&mut self) -> Outcome {
        self.refuse(&FrameError::invalid(
            None,
            "binary messages are not part of the protocol: send JSON text frames",
        ))
    }

    fn refuse(&mut self, e: &FrameError) -> Outcome {
        self.errors += 1;
        protocol::write_error(&mut self.out, e);
        Outcome::Refused(e.code)
    }

    fn note_seq(&mut self, seq: u64) {
        match self.last_seq {
            Some(last) if seq <= last => self.out_of_order += 1,
            _ => self.last_seq = Some(seq),
        }
    }

    fn estimate(&mut self, f: &protocol::ClientFrame) -> Result<(), FrameError> {
        let cal = &*self.calibration;
        let s = match &cal.normalization {
            Some(n) => {
                protocol::check_range(f.seq, &f.s, protocol::RAW_RANGE, "raw")?;
                let s = n.apply(&f.s); // eq 2.6
                protocol::check_range(
                    f.seq,
                    &s,
                    protocol::NORMALIZED_RANGE,
                    "after this calibration's normalization",
                )?;
                s
            }
            None => {
                protocol::check_range(f.seq, &f.s, protocol::NORMALIZED_RANGE, "normalized")?;
                f.s
            }
        };
        let est = cal
            .model
            .estimate(&s, self.estimator)
            .map_err(|e| FrameError {
                seq: Some(f.seq),
                code: protocol::codes::ESTIMATION_FAILED,
                detail: e.to_string(),
            })?;
        // serde_json writes a NaN as `null`: never send one where a number belongs.
        if est.angles.iter().chain(&est.ratios).any(|v| !v.is_finite()) {
            return Err(FrameError {
                seq: Some(f.seq),
                code: protocol::codes::ESTIMATION_FAILED,
                detail: "the estimate is not finite for these sensor values".into(),
            });
        }
        protocol::write_estimate(
            &mut self.out,
            &EstimateOut {
                seq: f.seq,
                angles: &est.angles,
                motion_names: cal.model.motion_names(),
                ratios: &est.ratios,
                t: f.t.as_ref(),
            },
        );
        Ok(())
    }

    /// The JSON text answering the last frame.
    pub fn output(&self) -> &str {
        // Only serde_json writes into `out`, and it writes UTF-8.
        std::str::from_utf8(&self.out).expect("serde_json writes UTF-8")
    }

    pub fn calibration_id(&self) -> &str {
        &self.calibration.id
    }
    pub fn estimator(&self) -> EstimatorKind {
        self.estimator
    }
    /// Frames answered with an estimate.
    pub fn frames(&self) -> u64 {
        self.frames
    }
    /// Frames answered with an error frame.
    pub fn errors(&self) -> u64 {
        self.errors
    }
    /// Frames whose `seq` was not above every earlier one.
    pub fn out_of_order(&self) -> u64 {
        self.out_of_order
    }
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }
}
