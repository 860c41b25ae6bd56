//! Writes a client can retry: the rules of `Idempotency-Key` (after Stripe's API and
//! the IETF's `Idempotency-Key` header draft).
//!
//! A write sent with a key stores its answer in its own transaction (see
//! [`crate::store::idempotency`]). A retry with the same key and the same request
//! (method, path and body, compared by SHA-256) gets the stored answer again, from any
//! server and after a crash, and the write is not done twice; the same key with another
//! request is refused (422). Keys are the principal's own: another principal's use of
//! the same text is another key. Answers are kept for `--idempotency-ttl` (24 hours by
//! default); after that the key is new again.
//!
//! What is stored is sealed with ChaCha20-Poly1305 under a key derived from the
//! principal and the client's key (HMAC-SHA256), and indexed by another digest of them:
//! the client's key is not stored, so the table holds no token (a token-creating
//! answer holds the token's text) and no personal data readable without it.
use super::auth::Principal;
use super::{Service, ServiceError};
use crate::store::{Answering, Sealed, StoreError, StoredAnswer};
use chacha20poly1305::aead::{Aead, KeyInit};
use chacha20poly1305::{ChaCha20Poly1305, Nonce};
use hmac::{Hmac, Mac};
use sha2::{Digest, Sha256};
use std::time::Duration;

/// How long a stored answer is kept by default.
pub const DEFAULT_TTL: Duration = Duration::from_secs(24 * 3600);
/// The longest key taken, in bytes (the draft leaves it open; a UUID is 36).
pub const MAX_KEY_LEN: usize = 255;

/// An `Idempotency-Key` header's value: 1 to [`MAX_KEY_LEN`] visible ASCII characters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RetryKey(String);

impl RetryKey {
    pub fn parse(value: &[u8]) -> Result<RetryKey, ServiceError> {
        let bad = |why: &str| ServiceError::invalid(format!("the Idempotency-Key header {why}"));
        // The draft's header is a structured-field string (quoted); the quotes, when
        // sent, are taken as part of the key, as any visible character is.
        if value.is_empty() {
            return Err(bad("is empty"));
        }
        if value.len() > MAX_KEY_LEN {
            return Err(bad(&format!("is longer than {MAX_KEY_LEN} characters")));
        }
        if !value.iter().all(|b| b.is_ascii_graphic()) {
            return Err(bad("must be visible ASCII characters, e.g. a UUID"));
        }
        Ok(RetryKey(String::from_utf8_lossy(value).into_owned()))
    }
}

/// What a transport knows of a request sent with a key.
#[derive(Debug, Clone)]
pub struct KeyedRequest {
    pub key: RetryKey,
    /// The method and path, e.g. `POST /v1/calibrations`.
    pub operation: String,
    /// The SHA-256 of the body's bytes.
    pub body_digest: [u8; 32],
}

/// An answer as a transport sends it, and as it is stored.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Answer {
    pub status: u16,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub location: Option<String>,
    pub body: serde_json::Value,
    /// The calibration it is about, so erasing its user erases the answer too.
    #[serde(skip)]
    pub object: Option<String>,
}

/// What a keyed write did: the write, or the answer stored by the first one.
#[derive(Debug)]
pub enum Outcome<T> {
    Fresh(T),
    Replayed(Answer),
}

/// One keyed request of one principal.
#[derive(Clone)]
pub struct Retry {
    key_hash: String,
    seal_key: [u8; 32],
    fingerprint: String,
    ttl: Duration,
}

/// A keyed request with how its transport renders the answer of what it wrote, and
/// so how that answer is sealed for storing.
pub struct Keyed<'a, T> {
    retry: Retry,
    seal: Box<dyn Fn(&T) -> Sealed + Send + Sync + 'a>,
}

impl<T> Keyed<'_, T> {
    /// What seals the answer of what the write wrote, for the store to keep in the
    /// write's own transaction.
    fn answering(&self) -> Answering<'_, T> {
        &*self.seal
    }
}

/// What a key's digest, the stored answers' index, is derived under.
const KEY_LABEL: &[u8] = b"handfit idempotency key v1";

fn derived(label: &[u8], principal: &Principal, key: &RetryKey) -> [u8; 32] {
    let mut m = <Hmac<Sha256> as Mac>::new_from_slice(label).expect("HMAC takes any key length");
    m.update(principal.id.as_deref().unwrap_or("").as_bytes());
    m.update(&[0]);
    m.update(key.0.as_bytes());
    m.finalize().into_bytes().into()
}

impl Retry {
    pub fn new(principal: &Principal, request: &KeyedRequest, ttl: Duration) -> Retry {
        let mut f = Sha256::new();
        f.update(request.operation.as_bytes());
        f.update([0]);
        f.update(request.body_digest);
        Retry {
            key_hash: hex::encode(derived(KEY_LABEL, principal, &request.key)),
            seal_key: derived(b"handfit idempotency seal v1", principal, &request.key),
            fingerprint: hex::encode(f.finalize()),
            ttl,
        }
    }

    /// The answer sealed for storing.
    pub fn seal(&self, answer: &Answer) -> Sealed {
        let nonce: [u8; 12] = rand::random();
        // Serializing a JSON value with string keys cannot fail.
        let plain = serde_json::to_vec(answer).expect("serializable answer");
        let sealed = ChaCha20Poly1305::new(&self.seal_key.into())
            .encrypt(Nonce::from_slice(&nonce), plain.as_slice())
            .expect("ChaCha20-Poly1305 seals any length the server makes");
        Sealed {
            key_hash: self.key_hash.clone(),
            fingerprint: self.fingerprint.clone(),
            status: answer.status,
            nonce: nonce.to_vec(),
            sealed,
            object: answer.object.clone(),
            ttl: self.ttl,
        }
    }

    /// The stored answer for this request, or why it cannot be given.
    fn open(&self, stored: &StoredAnswer) -> Result<Answer, ServiceError> {
        if stored.fingerprint != self.fingerprint {
            return Err(ServiceError::Unprocessable(
                "this Idempotency-Key was used with another request (method, path or body); use a new key for a new request".into(),
            ));
        }
        let nonce: [u8; 12] = stored.nonce.as_slice().try_into().map_err(|_| {
            ServiceError::internal("opening a stored answer", OpenFailed("nonce length"))
        })?;
        let plain = ChaCha20Poly1305::new(&self.seal_key.into())
            .decrypt(Nonce::from_slice(&nonce), stored.sealed.as_slice())
            .map_err(|_| ServiceError::internal("opening a stored answer", OpenFailed("tag")))?;
        serde_json::from_slice(&plain)
            .map_err(|e| ServiceError::internal("reading a stored answer", e))
    }
}

#[derive(Debug, thiserror::Error)]
#[error("the stored answer does not open ({0})")]
struct OpenFailed(&'static str);

impl Service {
    /// A principal's keyed request, when it has a key, with how its transport renders
    /// the answer of what it writes.
    pub fn keyed<'a, T>(
        &self,
        principal: &Principal,
        request: Option<&KeyedRequest>,
        render: &'a (dyn Fn(&T) -> Answer + Send + Sync),
    ) -> Option<Keyed<'a, T>> {
        request.map(|r| {
            let retry = Retry::new(principal, r, self.idempotency_ttl);
            let sealing = retry.clone();
            Keyed {
                retry,
                seal: Box::new(move |written: &T| sealing.seal(&render(written))),
            }
        })
    }

    /// Whether `principal` has a stored answer under `key`, whatever the request it
    /// answered (one read by the key's digest).
    pub async fn answered_before(
        &self,
        principal: &Principal,
        key: &RetryKey,
    ) -> Result<bool, ServiceError> {
        let key_hash = hex::encode(derived(KEY_LABEL, principal, key));
        Ok(self.store.answer_stored(&key_hash).await?)
    }

    /// The answer stored for this request, if it was made before.
    pub async fn replay(&self, retry: &Retry) -> Result<Option<Answer>, ServiceError> {
        match self.store.stored_answer(&retry.key_hash).await? {
            Some(stored) => Ok(Some(retry.open(&stored)?)),
            None => Ok(None),
        }
    }

    /// A write made once per key: a request made before gets the answer stored for it,
    /// and `work` is not run again; else `work` writes, given what seals its answer into
    /// the write's own transaction (`None` for an unkeyed request), and when another
    /// write with the key committed first, this one's (rolled back) result gives way to
    /// that one's answer.
    pub(super) async fn write_once<'k, R, F, W>(
        &self,
        keyed: Option<&'k Keyed<'k, R>>,
        work: F,
    ) -> Result<Outcome<R>, ServiceError>
    where
        F: FnOnce(Option<Answering<'k, R>>) -> W,
        W: Future<Output = Result<R, ServiceError>>,
    {
        if let Some(k) = keyed
            && let Some(answer) = self.replay(&k.retry).await?
        {
            return Ok(Outcome::Replayed(answer));
        }
        let written = work(keyed.map(Keyed::answering)).await;
        self.finish(keyed, written).await
    }

    /// The last step of a keyed write: its result, or the stored answer when another
    /// write with the key committed first (this one was rolled back).
    async fn finish<R>(
        &self,
        keyed: Option<&Keyed<'_, R>>,
        result: Result<R, ServiceError>,
    ) -> Result<Outcome<R>, ServiceError> {
        match (result, keyed) {
            (Err(ServiceError::Store(StoreError::KeyTaken)), Some(k)) => {
                match self.replay(&k.retry).await? {
                    Some(answer) => Ok(Outcome::Replayed(answer)),
                    // Taken, then expired and pruned in between: it is new again.
                    None => Err(ServiceError::Store(StoreError::KeyTaken)),
                }
            }
            (result, _) => result.map(Outcome::Fresh),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(key: &str, body: &[u8]) -> KeyedRequest {
        KeyedRequest {
            key: RetryKey::parse(key.as_bytes()).unwrap(),
            operation: "POST /v1/calibrations".into(),
            body_digest: Sha256::digest(body).into(),
        }
    }

    #[test]
    fn keys_are_visible_ascii_of_bounded_length() {
        assert!(RetryKey::parse(b"8e03978e-40d5-43e8-bc93-6894a57f9324").is_ok());
        assert_eq!(
            RetryKey::parse(b"\"abc\"").unwrap(),
            RetryKey("\"abc\"".into())
        );
        for bad in [&b""[..], b"a b", b"\xff", &[b'k'; 256]] {
            assert!(RetryKey::parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn answers_open_for_their_own_request_only() {
        let alice = Principal {
            id: Some("alice".into()),
            ..Principal::anonymous()
        };
        let r = Retry::new(&alice, &request("k1", b"{}"), DEFAULT_TTL);
        let answer = Answer {
            status: 201,
            location: Some("/v1/clients/x".into()),
            body: serde_json::json!({"token": "hf_secret"}),
            object: None,
        };
        let sealed = r.seal(&answer);
        assert!(!String::from_utf8_lossy(&sealed.sealed).contains("hf_secret"));
        let stored = StoredAnswer {
            fingerprint: sealed.fingerprint.clone(),
            status: sealed.status,
            nonce: sealed.nonce.clone(),
            sealed: sealed.sealed.clone(),
        };
        assert_eq!(r.open(&stored).unwrap(), answer);
        // Another body with the same key: refused, 422.
        let other = Retry::new(&alice, &request("k1", b"{\"x\":1}"), DEFAULT_TTL);
        assert_eq!(other.key_hash, r.key_hash);
        assert_eq!(
            other.open(&stored).unwrap_err().problem().code,
            crate::problem::ProblemCode::UnprocessableInput
        );
        // Another principal's key of the same text is another key.
        let bob = Principal {
            id: Some("bob".into()),
            ..Principal::anonymous()
        };
        assert_ne!(
            Retry::new(&bob, &request("k1", b"{}"), DEFAULT_TTL).key_hash,
            r.key_hash
        );
        // A tampered seal does not open.
        let mut broken = stored.clone();
        broken.sealed[0] ^= 1;
        assert!(r.open(&broken).is_err());
    }
}
