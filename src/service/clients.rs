//! Clients as stored principals, managed by the admin: create one (with its first
//! token), list and read them (the configured principals listed beside), draw another
//! token (rotation: the old one works until it is revoked), revoke a token, delete a
//! client (its tokens revoked with it). A token's text is drawn here and answered
//! once; only its SHA-256 is stored, and it is never logged.
//!
//! Revocation reaches every server through the store: each polls the principals'
//! change sequence every [`REVOCATION_POLL`] ([`Service::watch_revocations`]) and
//! closes the streams opened with a token revoked since, with close code
//! [`crate::service::sessions::CLOSE_REVOKED`], and those of calibrations erased since
//! (`DELETE /v1/users/{user}` bumps the same sequence), with
//! [`crate::service::sessions::CLOSE_ERASED`]. Requests need no poll: every one that
//! presents a stored token looks it up.
use super::audit::action;
use super::auth::{CONFIGURED_PREFIX, Caller, draw_token, token_digest};
use super::idempotency::{Keyed, Outcome};
use super::input::Name;
use super::{Service, ServiceError};
use crate::store::{Answering, ClientRow, ClientScope, TokenRow};
use std::time::Duration;

/// How often a server looks for revocations made on any server.
pub const REVOCATION_POLL: Duration = Duration::from_millis(500);

/// A client as listed: stored, or configured on the command line (`configured`; such
/// a principal's token is not stored and cannot be revoked here).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ClientView {
    pub id: String,
    pub name: String,
    pub scope: ClientScope,
    pub configured: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub created_at: Option<String>,
    pub tokens: Vec<TokenRow>,
}

impl From<ClientRow> for ClientView {
    fn from(c: ClientRow) -> ClientView {
        ClientView {
            id: c.id,
            name: c.name,
            scope: c.scope,
            configured: false,
            created_at: Some(c.created_at),
            tokens: c.tokens,
        }
    }
}

/// A token just drawn: its text is in this answer only.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DrawnToken {
    pub id: String,
    pub token: String,
    pub created_at: String,
}

fn unknown_client(id: &str) -> ServiceError {
    ServiceError::NotFound {
        what: "client",
        id: id.to_string(),
    }
}

fn configured_refused(id: &str) -> Option<ServiceError> {
    id.starts_with(CONFIGURED_PREFIX).then(|| {
        ServiceError::Conflict(format!(
            "client {} is configured on the command line (--admin-token, --client-tokens); change it there",
            crate::problem::echo(id)
        ))
    })
}

impl Service {
    /// A new client of `scope` (a client by default) with its first token.
    pub async fn create_client(
        &self,
        caller: &Caller,
        name: String,
        scope: Option<ClientScope>,
        keyed: Option<&Keyed<'_, (ClientView, DrawnToken)>>,
    ) -> Result<Outcome<(ClientView, DrawnToken)>, ServiceError> {
        let entry = &self.entry(caller, action::CLIENT_CREATE, None);
        let result = self
            .write_once(keyed, |answering| async move {
                let name = Name::parse("name", name)?;
                if self.access.configured_names().any(|n| n == name.as_str()) {
                    return Err(ServiceError::Conflict(format!(
                        "the name {:?} is a configured principal's",
                        name.as_str()
                    )));
                }
                let token = draw_token();
                let scope = scope.unwrap_or(ClientScope::Client);
                let audit = entry
                    .clone()
                    .with_detail(serde_json::json!({"name": name.as_str(), "scope": scope}));
                let answer = |row: &ClientRow| {
                    let first = &row.tokens[0];
                    (
                        ClientView::from(row.clone()),
                        DrawnToken {
                            id: first.id.clone(),
                            token: token.clone(),
                            created_at: first.created_at.clone(),
                        },
                    )
                };
                let sealed = answering.map(|render| move |row: &ClientRow| render(&answer(row)));
                let row = self
                    .store
                    .insert_client(
                        name.as_str(),
                        scope,
                        &hex::encode(token_digest(&token)),
                        &audit,
                        sealed.as_ref().map(|f| f as Answering<'_, ClientRow>),
                    )
                    .await?;
                self.access.stored_token_drawn();
                tracing::info!(id = %row.id, name = %row.name, scope = scope.as_str(), "client created");
                Ok(answer(&row))
            })
            .await;
        self.refused(entry, result).await
    }

    /// The configured principals, then the stored clients by name.
    pub async fn list_clients(&self) -> Result<Vec<ClientView>, ServiceError> {
        let stored = self.store.list_clients().await?;
        Ok(self
            .access
            .configured()
            .map(|p| ClientView {
                id: p.id.clone().unwrap_or_default(),
                name: p.name.clone(),
                scope: p.scope,
                configured: true,
                created_at: None,
                tokens: Vec::new(),
            })
            .chain(stored.into_iter().map(ClientView::from))
            .collect())
    }

    pub async fn client(&self, id: &str) -> Result<ClientView, ServiceError> {
        if let Some(p) = self
            .access
            .configured()
            .find(|p| p.id.as_deref() == Some(id))
        {
            return Ok(ClientView {
                id: id.to_string(),
                name: p.name.clone(),
                scope: p.scope,
                configured: true,
                created_at: None,
                tokens: Vec::new(),
            });
        }
        self.store
            .get_client(id)
            .await?
            .map(ClientView::from)
            .ok_or_else(|| unknown_client(id))
    }

    /// Another token for a client that is not deleted (rotation: revoke the old one
    /// once the new one is in use).
    pub async fn draw_client_token(
        &self,
        caller: &Caller,
        client_id: &str,
        keyed: Option<&Keyed<'_, DrawnToken>>,
    ) -> Result<Outcome<DrawnToken>, ServiceError> {
        let entry = &self
            .entry(caller, action::TOKEN_CREATE, None)
            .with_detail(serde_json::json!({"client": client_id}));
        let result = self
            .write_once(keyed, |answering| async move {
                if let Some(e) = configured_refused(client_id) {
                    return Err(e);
                }
                let token = draw_token();
                let drawn = |row: &TokenRow| DrawnToken {
                    id: row.id.clone(),
                    token: token.clone(),
                    created_at: row.created_at.clone(),
                };
                let sealed = answering.map(|render| move |row: &TokenRow| render(&drawn(row)));
                let row = self
                    .store
                    .insert_token(
                        client_id,
                        &hex::encode(token_digest(&token)),
                        entry,
                        sealed.as_ref().map(|f| f as Answering<'_, TokenRow>),
                    )
                    .await?
                    .ok_or_else(|| unknown_client(client_id))?;
                self.access.stored_token_drawn();
                tracing::info!(client = client_id, token = %row.id, "token drawn");
                Ok(drawn(&row))
            })
            .await;
        self.refused(entry, result).await
    }

    /// Revokes a token: refused on the next request on every server, its streams here
    /// closed now and elsewhere within a poll. Revoking a revoked token changes nothing.
    pub async fn revoke_client_token(
        &self,
        caller: &Caller,
        client_id: &str,
        token_id: &str,
    ) -> Result<(), ServiceError> {
        let entry = self
            .entry(caller, action::TOKEN_REVOKE, Some(token_id))
            .with_detail(serde_json::json!({"client": client_id}));
        let result = async {
            if let Some(e) = configured_refused(client_id) {
                return Err(e);
            }
            match self.store.revoke_token(client_id, token_id, &entry).await? {
                None => Err(ServiceError::NotFound {
                    what: "token",
                    id: token_id.to_string(),
                }),
                Some(_) => {
                    self.sessions.close_for_tokens(&[token_id.to_string()]);
                    self.look_again().await;
                    tracing::info!(client = client_id, token = token_id, "token revoked");
                    Ok(())
                }
            }
        }
        .await;
        self.refused(&entry, result).await
    }

    /// Deletes a client: its tokens revoked, its streams closed; its calibrations stay
    /// (the admin sees them; erase them with `DELETE /v1/users/{user}`). A deleted
    /// client is gone from the listing and answers 404; its row stays, so its name is
    /// not used twice and its audit entries keep naming it.
    pub async fn delete_client(&self, caller: &Caller, id: &str) -> Result<(), ServiceError> {
        let entry = self.entry(caller, action::CLIENT_DELETE, Some(id));
        let result = async {
            if let Some(e) = configured_refused(id) {
                return Err(e);
            }
            let tokens: Vec<String> = match self.store.get_client(id).await? {
                Some(c) => c.tokens.into_iter().map(|t| t.id).collect(),
                None => return Err(unknown_client(id)),
            };
            match self.store.delete_client(id, &entry).await? {
                Some(true) => {}
                _ => return Err(unknown_client(id)),
            }
            self.sessions.close_for_tokens(&tokens);
            self.look_again().await;
            tracing::info!(id, "client deleted");
            Ok(())
        }
        .await;
        self.refused(&entry, result).await
    }

    /// Polls at once after a revocation here, so this server knows now whether any
    /// live stored token is left (the open mode comes back with the last one) rather
    /// than at its next poll; revocations made elsewhere that the poll finds are closed
    /// here too. A failed poll is left to the next one.
    async fn look_again(&self) {
        if let Ok(polled) = self.access.poll().await {
            self.close_polled(&polled);
        }
    }

    /// Closes the streams here of what a poll found: tokens revoked (4001) and
    /// calibrations erased (4004), on this server or another. This server's own
    /// erasures closed their streams already; closing them again does nothing.
    fn close_polled(&self, polled: &super::auth::Polled) {
        let revoked = &polled.revoked_tokens;
        if !revoked.is_empty() {
            let closed = self.sessions.close_for_tokens(revoked);
            tracing::info!(
                tokens = revoked.len(),
                closed,
                "revoked tokens' streams closed"
            );
        }
        let erased = &polled.erased_calibrations;
        if !erased.is_empty() {
            let closed = self.sessions.close_for_calibrations(erased);
            tracing::info!(
                calibrations = erased.len(),
                closed,
                "erased calibrations' streams closed"
            );
        }
    }

    /// Starts the task that polls for revocations and erasures made on any server and
    /// closes their streams here, until the server shuts down.
    pub fn watch_revocations(&self) {
        let service = self.clone();
        let stop = self.sessions.shutdown_token().clone();
        tokio::spawn(async move {
            let mut every = tokio::time::interval(REVOCATION_POLL);
            every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            loop {
                tokio::select! {
                    () = stop.cancelled() => return,
                    _ = every.tick() => {}
                }
                match service.access.poll().await {
                    Ok(polled) => service.close_polled(&polled),
                    Err(e) => {
                        tracing::debug!(error = %crate::error_chain::chain(&e), "revocations could not be read; trying again")
                    }
                }
            }
        });
    }
}
