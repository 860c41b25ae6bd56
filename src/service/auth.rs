//! Who is asking, and what they may see: principals and the rules of access.
//!
//! A principal has a name and a scope: `admin` (everything) or `client` (the
//! calibrations it created, and nothing of anyone else's). Principals come from two
//! places: the command line (`--admin-token` is the principal `admin`; each of
//! `--client-tokens` is one, named `name:token` or by its position, `client-1`, ...),
//! and the store (clients made over REST, each with tokens the server draws, kept as
//! hashes only). A calibration's owner is its creator's id: a stored client's id, or
//! `config:<name>` for a configured principal (so a configured client keeps its
//! calibrations across restarts as long as its name stays).
//!
//! Tokens are compared as SHA-256 digests, in constant time against every configured
//! one, so timing says nothing about which; a token of the server's own form (`hf_`
//! and 64 hex digits) that matches none is looked up by its digest in the store, so a
//! revocation on any server counts on the next request everywhere.
//!
//! The open mode (no client tokens configured and none live in the store) lets client
//! endpoints be used without a token, by an anonymous principal that sees every
//! calibration: a laptop's set-up. Calibrations made then have no owner, and once
//! clients are required only the admin sees them. Whether live stored tokens exist is
//! refreshed by the revocation watcher ([`Access::poll`]), so a server learns that
//! another made the first client within one poll.
//!
//! Transports extract the presented credential ([`Presented`]); the rules are here.
use super::ServiceError;
use crate::store::{Actor, ClientScope, Store};
use sha2::{Digest, Sha256};
use std::net::IpAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use subtle::ConstantTimeEq;

/// The form of the tokens the server draws: this prefix and 256 random bits in hex.
pub const TOKEN_PREFIX: &str = "hf_";
/// Random bytes in a drawn token.
const TOKEN_BYTES: usize = 32;
/// The owner-id prefix of principals configured on the command line.
pub const CONFIGURED_PREFIX: &str = "config:";

/// A presented credential, as a transport found it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presented<'a> {
    /// None at all.
    Missing,
    /// A credential in a form the server does not take (e.g. not `Bearer <token>`);
    /// the text says what was expected.
    Malformed(&'static str),
    Token(&'a str),
}

impl<'a> Presented<'a> {
    /// The credential of an `Authorization` header's value: `Bearer <token>`.
    pub fn from_authorization(value: Option<&'a [u8]>) -> Presented<'a> {
        let Some(value) = value else {
            return Presented::Missing;
        };
        let Ok(value) = std::str::from_utf8(value) else {
            return Presented::Malformed("the Authorization header is not valid text");
        };
        match value.split_once(' ') {
            Some((scheme, token))
                if scheme.eq_ignore_ascii_case("bearer") && !token.trim().is_empty() =>
            {
                Presented::Token(token.trim())
            }
            _ => Presented::Malformed("the Authorization header must be `Bearer <token>`"),
        }
    }
}

/// Who is asking.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Principal {
    /// The owner id of what it creates; `None` for the open mode's anonymous client.
    pub id: Option<String>,
    pub name: String,
    pub scope: ClientScope,
    /// The stored token it presented: its revocation closes the streams opened with it.
    pub token_id: Option<String>,
}

impl Principal {
    /// The open mode's client: sees every calibration, owns none.
    pub fn anonymous() -> Principal {
        Principal {
            id: None,
            name: "anonymous".into(),
            scope: ClientScope::Client,
            token_id: None,
        }
    }

    pub fn is_admin(&self) -> bool {
        self.scope == ClientScope::Admin
    }

    /// The owner to keep when listing: `None` sees all (the admin, the open mode).
    pub fn owner_filter(&self) -> Option<&str> {
        if self.is_admin() {
            None
        } else {
            self.id.as_deref()
        }
    }

    /// True when this principal may see an object owned by `owner`.
    pub fn may_see(&self, owner: Option<&str>) -> bool {
        match self.owner_filter() {
            None => true,
            Some(me) => owner == Some(me),
        }
    }
}

/// A principal and the address it asks from, as audit entries record them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    pub principal: Principal,
    pub address: Option<IpAddr>,
}

impl Caller {
    pub fn actor(&self) -> Actor {
        Actor {
            principal: self.principal.id.clone(),
            principal_name: Some(self.principal.name.clone()),
            address: self.address.map(|a| a.to_string()),
        }
    }
}

/// The SHA-256 of a token's text: what is stored and compared.
pub fn token_digest(token: &str) -> [u8; 32] {
    Sha256::digest(token.as_bytes()).into()
}

/// A new token of the server's own form; its digest is what gets stored.
pub fn draw_token() -> String {
    let bytes: [u8; TOKEN_BYTES] = rand::random();
    format!("{TOKEN_PREFIX}{}", hex::encode(bytes))
}

/// True for text of the server's own token form (so worth a lookup in the store).
/// Public for the fuzz targets.
pub fn drawn_form(token: &str) -> bool {
    token
        .strip_prefix(TOKEN_PREFIX)
        .is_some_and(|h| h.len() == 2 * TOKEN_BYTES && h.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// A principal configured on the command line.
#[derive(Debug, Clone)]
struct Configured {
    principal: Principal,
    digest: [u8; 32],
}

/// Why a `--client-tokens` entry cannot be taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfiguredError {
    #[error("--client-tokens: entry {position} is empty")]
    Empty { position: usize },
    #[error("--client-tokens: the name {0:?} is given twice")]
    DuplicateName(String),
    #[error("--client-tokens: the name \"admin\" is the admin's")]
    AdminName,
}

/// A name of a configured principal: 1-64 of letters, digits, `_` and `-`.
fn is_configured_name(s: &str) -> bool {
    (1..=64).contains(&s.len())
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// The `--client-tokens` entries as (name, token): `name:token`, or a bare token
/// named by its position from 1 (`client-1`). A token that itself holds `:` after
/// text that is not a name is taken whole, so no existing token changes meaning.
pub fn configured_clients(entries: &[String]) -> Result<Vec<(String, String)>, ConfiguredError> {
    let mut out: Vec<(String, String)> = Vec::with_capacity(entries.len());
    for (i, entry) in entries.iter().enumerate() {
        let entry = entry.trim();
        let (name, token) = match entry.split_once(':') {
            Some((name, token)) if is_configured_name(name) && !token.is_empty() => {
                (name.to_string(), token.to_string())
            }
            _ => (format!("client-{}", i + 1), entry.to_string()),
        };
        if token.is_empty() {
            return Err(ConfiguredError::Empty { position: i + 1 });
        }
        if name == "admin" {
            return Err(ConfiguredError::AdminName);
        }
        if out.iter().any(|(n, _)| *n == name) {
            return Err(ConfiguredError::DuplicateName(name));
        }
        out.push((name, token));
    }
    Ok(out)
}

/// The rules of access; cheap to clone.
#[derive(Clone)]
pub struct Access {
    /// The admin first, then the configured clients.
    configured: Arc<Vec<Configured>>,
    clients_configured: bool,
    /// Some stored client has a live token (refreshed by [`Access::poll`]).
    stored_tokens: Arc<AtomicBool>,
    /// The sequence number of principals' changes last seen by [`Access::poll`].
    seen_seq: Arc<AtomicI64>,
    store: Store,
}

impl Access {
    /// The admin token and the configured clients' (name, token).
    pub fn new(admin_token: &str, clients: &[(String, String)], store: Store) -> Access {
        let configured = |name: &str, scope, token: &str| Configured {
            principal: Principal {
                id: Some(format!("{CONFIGURED_PREFIX}{name}")),
                name: name.to_string(),
                scope,
                token_id: None,
            },
            digest: token_digest(token),
        };
        let mut all = vec![configured("admin", ClientScope::Admin, admin_token)];
        all.extend(
            clients
                .iter()
                .map(|(n, t)| configured(n, ClientScope::Client, t)),
        );
        Access {
            configured: Arc::new(all),
            clients_configured: !clients.is_empty(),
            stored_tokens: Arc::default(),
            seen_seq: Arc::new(AtomicI64::new(-1)),
            store,
        }
    }

    /// The configured principals, the admin first.
    pub fn configured(&self) -> impl Iterator<Item = &Principal> {
        self.configured.iter().map(|c| &c.principal)
    }

    /// The names of the configured principals (reserved: no stored client takes one).
    pub fn configured_names(&self) -> impl Iterator<Item = &str> {
        self.configured().map(|p| p.name.as_str())
    }

    /// True when client endpoints need a token.
    pub fn clients_need_tokens(&self) -> bool {
        self.clients_configured || self.stored_tokens.load(Ordering::Acquire)
    }

    /// Marks that a stored client now has a live token (one was just drawn here).
    pub(super) fn stored_token_drawn(&self) {
        self.stored_tokens.store(true, Ordering::Release);
    }

    /// The principal of a token, or why there is none.
    async fn identify(&self, token: &str) -> Result<Option<Principal>, ServiceError> {
        let digest = token_digest(token);
        let mut found: Option<&Configured> = None;
        // Every configured digest is compared, whatever matched.
        for c in self.configured.iter() {
            if bool::from(digest.ct_eq(&c.digest)) {
                found = Some(c);
            }
        }
        if let Some(c) = found {
            return Ok(Some(c.principal.clone()));
        }
        if !drawn_form(token) {
            return Ok(None);
        }
        Ok(self
            .store
            .token_owner(&hex::encode(digest))
            .await?
            .map(|o| Principal {
                id: Some(o.client_id),
                name: o.client_name,
                scope: o.scope,
                token_id: Some(o.token_id),
            }))
    }

    /// The client rule: any principal's token, or none at all in the open mode.
    pub async fn client(&self, presented: Presented<'_>) -> Result<Principal, ServiceError> {
        match presented {
            Presented::Missing if !self.clients_need_tokens() => Ok(Principal::anonymous()),
            Presented::Missing => Err(ServiceError::Unauthorized(
                "this endpoint needs a client token: `Authorization: Bearer <token>`".into(),
            )),
            Presented::Malformed(why) => Err(ServiceError::Unauthorized(why.into())),
            Presented::Token(t) => self.identify(t).await?.ok_or_else(|| {
                ServiceError::Forbidden(
                    "the token is not a valid client token (unknown or revoked)".into(),
                )
            }),
        }
    }

    /// The admin rule: a principal of scope `admin`.
    pub async fn admin(&self, presented: Presented<'_>) -> Result<Principal, ServiceError> {
        match presented {
            Presented::Missing => Err(ServiceError::Unauthorized(
                "this endpoint needs the admin token: `Authorization: Bearer <token>`".into(),
            )),
            Presented::Malformed(why) => Err(ServiceError::Unauthorized(why.into())),
            Presented::Token(t) => match self.identify(t).await? {
                Some(p) if p.is_admin() => Ok(p),
                _ => Err(ServiceError::Forbidden(
                    "the token is not an admin token".into(),
                )),
            },
        }
    }

    /// One look at the store's principals: whether live stored tokens exist, and the
    /// tokens revoked and calibrations erased since the last look (none the first
    /// time), for their streams to be closed.
    pub async fn poll(&self) -> Result<Polled, ServiceError> {
        let since = self.seen_seq.load(Ordering::Acquire);
        let r = self.store.revocations_since(since.max(0)).await?;
        self.stored_tokens
            .store(r.any_live_token, Ordering::Release);
        self.seen_seq.fetch_max(r.seq, Ordering::AcqRel);
        Ok(if since < 0 {
            Polled::default()
        } else {
            Polled {
                revoked_tokens: r.token_ids,
                erased_calibrations: r.erased,
            }
        })
    }
}

/// What a poll found changed on any server since the last.
#[derive(Debug, Default)]
pub struct Polled {
    pub revoked_tokens: Vec<String>,
    pub erased_calibrations: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bearer_forms() {
        let p = |v: &'static str| Presented::from_authorization(Some(v.as_bytes()));
        assert_eq!(Presented::from_authorization(None), Presented::Missing);
        assert_eq!(p("Bearer tok"), Presented::Token("tok"));
        assert_eq!(p("bearer  tok "), Presented::Token("tok"));
        for bad in ["Basic dXNlcg==", "Bearer ", "Bearer"] {
            assert!(matches!(p(bad), Presented::Malformed(_)), "{bad}");
        }
        assert!(matches!(
            Presented::from_authorization(Some(&[0xff, 0xfe])),
            Presented::Malformed(_)
        ));
    }

    #[test]
    fn configured_clients_are_named_by_position_or_by_name() {
        let e = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            configured_clients(&e(&["t1", "alice:t2", "a b:c"])).unwrap(),
            vec![
                ("client-1".into(), "t1".into()),
                ("alice".into(), "t2".into()),
                ("client-3".into(), "a b:c".into()),
            ]
        );
        assert_eq!(
            configured_clients(&e(&["x:1", "x:2"])),
            Err(ConfiguredError::DuplicateName("x".into()))
        );
        assert_eq!(
            configured_clients(&e(&["admin:1"])),
            Err(ConfiguredError::AdminName)
        );
        assert_eq!(
            configured_clients(&e(&["a", " "])),
            Err(ConfiguredError::Empty { position: 2 })
        );
        // A name with nothing after the colon is a token of its own.
        assert_eq!(
            configured_clients(&e(&["bob:"])).unwrap(),
            vec![("client-1".into(), "bob:".into())]
        );
    }

    #[test]
    fn drawn_tokens_have_the_servers_form() {
        let t = draw_token();
        assert!(drawn_form(&t), "{t}");
        assert_ne!(t, draw_token());
        assert!(!drawn_form("hf_abc"));
        assert!(!drawn_form(&t.replace("hf_", "xx_")));
        assert!(!drawn_form(&format!("{t}0")));
    }

    #[test]
    fn who_sees_what() {
        let client = |id: &str| Principal {
            id: Some(id.into()),
            name: id.into(),
            scope: ClientScope::Client,
            token_id: None,
        };
        let admin = Principal {
            scope: ClientScope::Admin,
            ..client("config:admin")
        };
        let a = client("a");
        assert!(a.may_see(Some("a")));
        assert!(!a.may_see(Some("b")));
        assert!(!a.may_see(None));
        assert_eq!(a.owner_filter(), Some("a"));
        assert!(admin.may_see(Some("b")) && admin.may_see(None));
        assert_eq!(admin.owner_filter(), None);
        let anon = Principal::anonymous();
        assert!(anon.may_see(Some("b")) && anon.may_see(None));
        assert_eq!(anon.owner_filter(), None);
    }
}
