//! Stream tickets: how a browser opens a stream without putting a token in a URL.
//! Browsers cannot set `Authorization` on a WebSocket, and a token in a query string
//! ends up in logs and histories; so a client that is allowed to stream asks for a
//! ticket over REST (token in the header) and opens the socket with `?ticket=`.
//!
//! A ticket is `<expiry>.<nonce>.<principal>.<mac>`: the Unix second it expires, 16
//! random bytes, the principal it was issued to (hex of its JSON: the stream is theirs,
//! and closes when their token is revoked), and an HMAC-SHA256 over the calibration
//! id, expiry, nonce and principal, keyed from the admin token. It needs no shared state, so every replica that shares the admin token
//! accepts every other's tickets. Each server takes a ticket once: a nonce it has seen
//! is refused until the ticket expires (a replay through another replica within the
//! ticket's lifetime is not detected: the lifetime is short for that reason).
use super::ServiceError;
use super::auth::Principal;
use hmac::{Hmac, Mac};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

/// How long a ticket is good for.
pub const TICKET_LIFETIME_S: u64 = 60;
/// Nonces remembered at most; past it the oldest expired ones go first, and when none
/// has expired new tickets are refused as the server being busy.
const MAX_REDEEMED: usize = 100_000;

#[derive(Clone)]
pub struct Tickets {
    key: [u8; 32],
    redeemed: Arc<Mutex<HashMap<[u8; 16], u64>>>,
}

/// A ticket issued for a calibration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Ticket {
    pub ticket: String,
    pub expires_in_s: u64,
}

fn now_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn refused() -> ServiceError {
    ServiceError::Forbidden(
        "the stream ticket is not valid for this calibration, has expired or was used already"
            .into(),
    )
}

impl Tickets {
    /// Tickets keyed from `secret` (the admin token).
    pub fn new(secret: &str) -> Tickets {
        let mut h = Sha256::new();
        h.update(b"handfit stream tickets v1\0");
        h.update(secret.as_bytes());
        Tickets {
            key: h.finalize().into(),
            redeemed: Arc::default(),
        }
    }

    fn mac(&self, calibration_id: &str, expiry: u64, nonce: &[u8; 16], who: &[u8]) -> Hmac<Sha256> {
        let mut m = Hmac::<Sha256>::new_from_slice(&self.key).expect("HMAC takes any key length");
        m.update(calibration_id.as_bytes());
        m.update(&[0]);
        m.update(&expiry.to_be_bytes());
        m.update(nonce);
        m.update(who);
        m
    }

    pub fn issue(&self, calibration_id: &str, principal: &Principal) -> Ticket {
        let nonce: [u8; 16] = rand::random();
        let expiry = now_s() + TICKET_LIFETIME_S;
        // Serializing plain strings cannot fail.
        let who = serde_json::to_vec(principal).expect("serializable principal");
        let mac = self
            .mac(calibration_id, expiry, &nonce, &who)
            .finalize()
            .into_bytes();
        Ticket {
            ticket: format!(
                "{expiry}.{}.{}.{}",
                hex::encode(nonce),
                hex::encode(&who),
                hex::encode(mac)
            ),
            expires_in_s: TICKET_LIFETIME_S,
        }
    }

    /// Accepts a ticket once, for the calibration it was issued for, before it
    /// expires: the principal it was issued to.
    pub fn redeem(&self, calibration_id: &str, ticket: &str) -> Result<Principal, ServiceError> {
        let mut parts = ticket.split('.');
        let (Some(expiry), Some(nonce), Some(who), Some(mac), None) = (
            parts.next(),
            parts.next(),
            parts.next(),
            parts.next(),
            parts.next(),
        ) else {
            return Err(refused());
        };
        let who = hex::decode(who).map_err(|_| refused())?;
        let expiry: u64 = expiry.parse().map_err(|_| refused())?;
        let nonce: [u8; 16] = hex::decode(nonce)
            .ok()
            .and_then(|n| n.try_into().ok())
            .ok_or_else(refused)?;
        let mac = hex::decode(mac).map_err(|_| refused())?;
        // Constant-time comparison of the MAC.
        self.mac(calibration_id, expiry, &nonce, &who)
            .verify_slice(&mac)
            .map_err(|_| refused())?;
        // Made by this key, so it is the JSON written by `issue`.
        let principal: Principal = serde_json::from_slice(&who).map_err(|_| refused())?;
        let now = now_s();
        if now > expiry {
            return Err(refused());
        }
        let mut seen = self.redeemed.lock().unwrap_or_else(|p| p.into_inner());
        if seen.contains_key(&nonce) {
            return Err(refused());
        }
        if seen.len() >= MAX_REDEEMED {
            seen.retain(|_, exp| *exp >= now);
            if seen.len() >= MAX_REDEEMED {
                return Err(ServiceError::Unavailable(
                    "too many stream tickets in use; try again shortly".into(),
                ));
            }
        }
        seen.insert(nonce, expiry);
        Ok(principal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ticket_opens_its_calibration_once() {
        let t = Tickets::new("adm");
        let p = Principal::anonymous();
        let ticket = t.issue("cal-1", &p);
        assert_eq!(ticket.expires_in_s, TICKET_LIFETIME_S);
        assert!(
            t.redeem("cal-2", &ticket.ticket).is_err(),
            "another calibration"
        );
        assert!(
            Tickets::new("other")
                .redeem("cal-1", &ticket.ticket)
                .is_err(),
            "another key"
        );
        assert_eq!(t.redeem("cal-1", &ticket.ticket).unwrap(), p);
        assert!(t.redeem("cal-1", &ticket.ticket).is_err(), "used once");
        // A replica with the same admin token takes it too.
        let replica = Tickets::new("adm");
        let second = t.issue("cal-1", &p);
        replica.redeem("cal-1", &second.ticket).unwrap();
        for bad in [
            "",
            "1.2",
            "x.y.z",
            "1.00.00.00",
            "1.00.00.00.00",
            &ticket.ticket.replace('.', ""),
        ] {
            assert!(t.redeem("cal-1", bad).is_err(), "{bad:?}");
        }
        // Tampered expiry.
        let mut parts: Vec<&str> = second.ticket.split('.').collect();
        let later = (parts[0].parse::<u64>().unwrap() + 1000).to_string();
        parts[0] = &later;
        assert!(t.redeem("cal-1", &parts.join(".")).is_err());
        // Tampered principal: another one's JSON under the same MAC.
        let third = t.issue("cal-1", &p);
        let mut parts: Vec<String> = third.ticket.split('.').map(String::from).collect();
        let admin = Principal {
            scope: crate::store::ClientScope::Admin,
            ..p.clone()
        };
        parts[2] = hex::encode(serde_json::to_vec(&admin).unwrap());
        assert!(t.redeem("cal-1", &parts.join(".")).is_err());
    }
}
