//! Clients as stored principals and their tokens (stored as hashes only), and the
//! sequence every change to them bumps in the same transaction (`auth_state`), which
//! servers poll to learn of revocations made anywhere.
use super::audit::Audit;
use super::conn::Lease;
use super::idempotency::{Answering, answer_in};
use super::{Lock, Store, StoreError};
use crate::clock::now_rfc3339;

/// How long the ids of erased calibrations are kept for the servers' polls. Decision:
/// ten minutes. Each server polls twice a second, and one started later holds no stream
/// of them; a server cut off from the database for longer would not close its streams
/// of them (their records are not stored either way: `record_session`), and the table
/// stays at ten minutes' erasures.
pub const ERASURES_KEPT: std::time::Duration = std::time::Duration::from_secs(10 * 60);

/// Whether any stored token is live, asked by every server at each poll (the open mode
/// is "no configured client token and no live stored one"); migration 0008's partial
/// index answers it without reading the revoked tokens kept for the audit.
const ANY_LIVE_TOKEN: &str = "SELECT id FROM client_tokens WHERE revoked_at IS NULL LIMIT 1";

/// What a principal may do: everything, or a client's own objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClientScope {
    Admin,
    Client,
}

impl ClientScope {
    pub fn as_str(self) -> &'static str {
        match self {
            ClientScope::Admin => "admin",
            ClientScope::Client => "client",
        }
    }

    fn parse(id: &str, s: &str) -> Result<ClientScope, StoreError> {
        match s {
            "admin" => Ok(ClientScope::Admin),
            "client" => Ok(ClientScope::Client),
            other => Err(StoreError::Invalid {
                what: "client",
                id: id.to_string(),
                detail: format!("scope {other:?}"),
            }),
        }
    }
}

/// A token as listed: never its text nor its hash.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct TokenRow {
    pub id: String,
    pub created_at: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub revoked_at: Option<String>,
}

/// A stored client with its tokens, oldest first.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ClientRow {
    pub id: String,
    pub name: String,
    pub scope: ClientScope,
    pub created_at: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deleted_at: Option<String>,
    pub tokens: Vec<TokenRow>,
}

/// Whom a live token belongs to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TokenOwner {
    pub client_id: String,
    pub client_name: String,
    pub scope: ClientScope,
    pub token_id: String,
}

/// Tokens revoked since a sequence number, and the sequence number now.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Revocations {
    pub seq: i64,
    pub token_ids: Vec<String>,
    /// Calibrations erased since (`DELETE /v1/users/{user}`), whose streams close.
    pub erased: Vec<String>,
    /// True when some client has a token that is not revoked.
    pub any_live_token: bool,
}

/// Bumps `auth_state.seq` and returns the new value; the row lock it takes orders
/// every change to principals by commit.
pub(super) async fn bump(c: &mut Lease) -> Result<i64, StoreError> {
    c.query("UPDATE auth_state SET seq = seq + 1 WHERE id = 1")
        .execute()
        .await?;
    Ok(c.query("SELECT seq FROM auth_state WHERE id = 1")
        .fetch_one()
        .await?
        .get("seq")?)
}

async fn insert_token(c: &mut Lease, client_id: &str, hash: &str) -> Result<TokenRow, StoreError> {
    let token = TokenRow {
        id: uuid::Uuid::new_v4().to_string(),
        created_at: now_rfc3339(),
        revoked_at: None,
    };
    c.query("INSERT INTO client_tokens (id, client_id, hash, created_at) VALUES ($1, $2, $3, $4)")
        .bind(token.id.as_str())
        .bind(client_id)
        .bind(hash)
        .bind(token.created_at.as_str())
        .execute()
        .await?;
    Ok(token)
}

async fn tokens_of(c: &mut Lease, client_id: &str) -> Result<Vec<TokenRow>, StoreError> {
    let rows = c
        .query("SELECT id, created_at, revoked_at FROM client_tokens WHERE client_id = $1 ORDER BY created_at, id")
        .bind(client_id)
        .fetch_all()
        .await?;
    rows.iter()
        .map(|r| {
            Ok(TokenRow {
                id: r.get("id")?,
                created_at: r.get("created_at")?,
                revoked_at: r.get("revoked_at")?,
            })
        })
        .collect()
}

async fn client_in(c: &mut Lease, id: &str) -> Result<Option<ClientRow>, StoreError> {
    let Some(r) = c
        .query("SELECT id, name, scope, created_at, deleted_at FROM clients WHERE id = $1")
        .bind(id)
        .fetch_optional()
        .await?
    else {
        return Ok(None);
    };
    let scope: String = r.get("scope")?;
    Ok(Some(ClientRow {
        scope: ClientScope::parse(id, &scope)?,
        id: r.get("id")?,
        name: r.get("name")?,
        created_at: r.get("created_at")?,
        deleted_at: r.get("deleted_at")?,
        tokens: tokens_of(c, id).await?,
    }))
}

impl Store {
    /// A new client with its first token (`hash` of its text). A name taken by another
    /// client, deleted ones included, is refused as a duplicate.
    pub async fn insert_client(
        &self,
        name: &str,
        scope: ClientScope,
        hash: &str,
        audit: &Audit,
        answering: Option<Answering<'_, ClientRow>>,
    ) -> Result<ClientRow, StoreError> {
        let id = uuid::Uuid::new_v4().to_string();
        self.write(Lock::Rows, async |c| {
            let taken = c
                .query("SELECT id FROM clients WHERE name = $1")
                .bind(name)
                .fetch_optional()
                .await?;
            if taken.is_some() {
                return Err(StoreError::DuplicateClient(name.to_string()));
            }
            let created_at = now_rfc3339();
            c.query("INSERT INTO clients (id, name, scope, created_at) VALUES ($1, $2, $3, $4)")
                .bind(id.as_str())
                .bind(name)
                .bind(scope.as_str())
                .bind(created_at.as_str())
                .execute()
                .await?;
            let token = insert_token(c, &id, hash).await?;
            bump(c).await?;
            audit.write_in(c, Some(&id)).await?;
            let row = ClientRow {
                id: id.clone(),
                name: name.to_string(),
                scope,
                created_at,
                deleted_at: None,
                tokens: vec![token],
            };
            answer_in(c, answering, &row).await?;
            Ok(row)
        })
        .await
    }

    /// The clients not deleted, by name.
    pub async fn list_clients(&self) -> Result<Vec<ClientRow>, StoreError> {
        self.read(async |c| {
            let ids: Vec<String> = c
                .query("SELECT id FROM clients WHERE deleted_at IS NULL ORDER BY name")
                .fetch_all()
                .await?
                .iter()
                .map(|r| r.get("id"))
                .collect::<Result<_, _>>()?;
            let mut out = Vec::with_capacity(ids.len());
            for id in ids {
                if let Some(row) = client_in(c, &id).await? {
                    out.push(row);
                }
            }
            Ok(out)
        })
        .await
    }

    /// A client that is not deleted.
    pub async fn get_client(&self, id: &str) -> Result<Option<ClientRow>, StoreError> {
        self.read(async |c| client_in(c, id).await)
            .await
            .map(|row| row.filter(|r| r.deleted_at.is_none()))
    }

    /// A new token for a client that is not deleted; `None` when there is none such.
    pub async fn insert_token(
        &self,
        client_id: &str,
        hash: &str,
        audit: &Audit,
        answering: Option<Answering<'_, TokenRow>>,
    ) -> Result<Option<TokenRow>, StoreError> {
        self.write(Lock::Rows, async |c| {
            let live = c
                .query("SELECT id FROM clients WHERE id = $1 AND deleted_at IS NULL")
                .bind(client_id)
                .fetch_optional()
                .await?;
            if live.is_none() {
                return Ok(None);
            }
            let token = insert_token(c, client_id, hash).await?;
            bump(c).await?;
            audit.write_in(c, Some(&token.id)).await?;
            answer_in(c, answering, &token).await?;
            Ok(Some(token))
        })
        .await
    }

    /// Revokes one of a client's tokens. `None`: no such token of this client;
    /// `Some(false)`: it was revoked already (nothing written).
    pub async fn revoke_token(
        &self,
        client_id: &str,
        token_id: &str,
        audit: &Audit,
    ) -> Result<Option<bool>, StoreError> {
        self.write(Lock::Rows, async |c| {
            let Some(r) = c
                .query("SELECT revoked_at FROM client_tokens WHERE id = $1 AND client_id = $2")
                .bind(token_id)
                .bind(client_id)
                .fetch_optional()
                .await?
            else {
                return Ok(None);
            };
            let revoked_at: Option<String> = r.get("revoked_at")?;
            if revoked_at.is_some() {
                return Ok(Some(false));
            }
            let seq = bump(c).await?;
            c.query("UPDATE client_tokens SET revoked_at = $1, revoked_seq = $2 WHERE id = $3")
                .bind(now_rfc3339())
                .bind(seq)
                .bind(token_id)
                .execute()
                .await?;
            audit.write_in(c, None).await?;
            Ok(Some(true))
        })
        .await
    }

    /// Deletes a client: marks it deleted and revokes its live tokens, in one
    /// transaction. `None`: no such client; `Some(false)`: deleted already.
    pub async fn delete_client(&self, id: &str, audit: &Audit) -> Result<Option<bool>, StoreError> {
        self.write(Lock::Rows, async |c| {
            let Some(r) = c
                .query("SELECT deleted_at FROM clients WHERE id = $1")
                .bind(id)
                .fetch_optional()
                .await?
            else {
                return Ok(None);
            };
            let deleted_at: Option<String> = r.get("deleted_at")?;
            if deleted_at.is_some() {
                return Ok(Some(false));
            }
            let seq = bump(c).await?;
            let now = now_rfc3339();
            c.query("UPDATE clients SET deleted_at = $1 WHERE id = $2")
                .bind(now.as_str())
                .bind(id)
                .execute()
                .await?;
            c.query("UPDATE client_tokens SET revoked_at = $1, revoked_seq = $2 WHERE client_id = $3 AND revoked_at IS NULL")
                .bind(now.as_str())
                .bind(seq)
                .bind(id)
                .execute()
                .await?;
            audit.write_in(c, None).await?;
            Ok(Some(true))
        })
        .await
    }

    /// The owner of a live (not revoked) token by the hash of its text.
    pub async fn token_owner(&self, hash: &str) -> Result<Option<TokenOwner>, StoreError> {
        let row = self
            .read(async |c| {
                Ok(c.query(
                    "SELECT t.id AS token_id, c.id AS client_id, c.name, c.scope FROM client_tokens t JOIN clients c ON c.id = t.client_id WHERE t.hash = $1 AND t.revoked_at IS NULL AND c.deleted_at IS NULL",
                )
                .bind(hash)
                .fetch_optional()
                .await?)
            })
            .await?;
        let Some(r) = row else { return Ok(None) };
        let client_id: String = r.get("client_id")?;
        let scope: String = r.get("scope")?;
        Ok(Some(TokenOwner {
            scope: ClientScope::parse(&client_id, &scope)?,
            client_name: r.get("name")?,
            token_id: r.get("token_id")?,
            client_id,
        }))
    }

    /// True when the token with this id is stored and not revoked.
    pub async fn token_is_live(&self, token_id: &str) -> Result<bool, StoreError> {
        self.read(async |c| {
            Ok(
                c.query("SELECT id FROM client_tokens WHERE id = $1 AND revoked_at IS NULL")
                    .bind(token_id)
                    .fetch_optional()
                    .await?
                    .is_some(),
            )
        })
        .await
    }

    /// Drops erasures older than [`ERASURES_KEPT`]: every server has polled them by then.
    pub async fn prune_erasures(&self) -> Result<u64, StoreError> {
        let kept = super::Retention {
            max_age: ERASURES_KEPT,
            max_rows: u64::MAX,
        };
        let Some(cutoff) = kept.cutoff() else {
            return Ok(0);
        };
        self.delete_older(
            "DELETE FROM erasures WHERE calibration_id IN (SELECT calibration_id FROM erasures WHERE erased_at < $1 LIMIT $2)",
            &cutoff,
        )
        .await
    }

    /// The tokens revoked and the calibrations erased after sequence number `since`,
    /// the sequence number now, and whether any live token is left (indexed reads).
    pub async fn revocations_since(&self, since: i64) -> Result<Revocations, StoreError> {
        self.read(async |c| {
            let seq: i64 = c
                .query("SELECT seq FROM auth_state WHERE id = 1")
                .fetch_one()
                .await?
                .get("seq")?;
            let (token_ids, erased) = if seq > since {
                let tokens = c
                    .query("SELECT id FROM client_tokens WHERE revoked_seq > $1")
                    .bind(since)
                    .fetch_all()
                    .await?
                    .iter()
                    .map(|r| r.get("id"))
                    .collect::<Result<_, _>>()?;
                let erased = c
                    .query("SELECT calibration_id FROM erasures WHERE seq > $1")
                    .bind(since)
                    .fetch_all()
                    .await?
                    .iter()
                    .map(|r| r.get("calibration_id"))
                    .collect::<Result<_, _>>()?;
                (tokens, erased)
            } else {
                (Vec::new(), Vec::new())
            };
            let any_live_token = c.query(ANY_LIVE_TOKEN).fetch_optional().await?.is_some();
            Ok(Revocations {
                seq,
                token_ids,
                erased,
                any_live_token,
            })
        })
        .await
    }
}

#[cfg(test)]
mod tests {
    #[tokio::test]
    async fn the_live_token_poll_reads_the_partial_index_not_the_revocations() {
        let db = sqlx::sqlite::SqlitePoolOptions::new()
            .max_connections(1)
            .connect("sqlite::memory:")
            .await
            .unwrap();
        super::super::sqlite::MIGRATOR.run(&db).await.unwrap();
        use sqlx::Row;
        let plan: Vec<String> =
            sqlx::query(&format!("EXPLAIN QUERY PLAN {}", super::ANY_LIVE_TOKEN))
                .fetch_all(&db)
                .await
                .unwrap()
                .iter()
                .map(|r| r.get("detail"))
                .collect();
        assert!(
            plan.iter().any(|d| d.contains("client_tokens_live")),
            "{plan:?}"
        );
    }
}
