-- Every server asks, every 500 ms, whether any stored token is live: the open mode is
-- "no configured client token and no live stored one". Revoked tokens keep their rows
-- for the audit, so without this index that question reads every revocation ever made.
CREATE INDEX client_tokens_live ON client_tokens (id) WHERE revoked_at IS NULL;
