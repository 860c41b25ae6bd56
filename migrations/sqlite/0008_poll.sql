-- What every server reads when it polls `auth_state` (every 500 ms).
--
-- Whether any stored token is live: the open mode is "no configured client token and
-- no live stored one". Revoked tokens keep their rows for the audit, so without this
-- index that question reads every revocation ever made.
CREATE INDEX client_tokens_live ON client_tokens (id) WHERE revoked_at IS NULL;

-- The calibrations erased by `DELETE /v1/users/{user}`, with the `auth_state.seq` the
-- erasure bumped, so that every server closes its streams of them (close code 4004),
-- not only the one that erased them. Only the id is kept (drawn at random: nothing of
-- the user), and only for ten minutes: a server polls twice a second, and one started
-- later has no stream of them.
CREATE TABLE erasures (
    calibration_id  TEXT PRIMARY KEY NOT NULL,
    seq             INTEGER NOT NULL,
    erased_at       TEXT NOT NULL              -- RFC 3339, UTC
) STRICT;
CREATE INDEX erasures_by_seq ON erasures (seq);
CREATE INDEX erasures_by_age ON erasures (erased_at);
