-- Clients as stored principals, the owner of each calibration, the client of each
-- session record, and the audit log.
--
-- A client has a name and a scope ("admin" or "client") and any number of tokens. A
-- token is stored only as the SHA-256 of its text (the text is shown once, when it is
-- drawn); a revoked token keeps its row, with the time and the revocation's sequence
-- number, so servers that poll `auth_state` learn which tokens were revoked since they
-- last looked and close those tokens' streams. A deleted client keeps its row too
-- (its calibrations and audit entries still name it), with its tokens revoked.
CREATE TABLE clients (
    id          TEXT PRIMARY KEY NOT NULL,
    name        TEXT NOT NULL UNIQUE,
    scope       TEXT NOT NULL CHECK (scope IN ('admin', 'client')),
    created_at  TEXT NOT NULL,            -- RFC 3339, UTC
    deleted_at  TEXT
) STRICT;

CREATE TABLE client_tokens (
    id           TEXT PRIMARY KEY NOT NULL,
    client_id    TEXT NOT NULL REFERENCES clients (id),
    hash         TEXT NOT NULL UNIQUE,     -- hex SHA-256 of the token's text
    created_at   TEXT NOT NULL,
    revoked_at   TEXT,
    revoked_seq  INTEGER                   -- auth_state.seq of its revocation
) STRICT;
CREATE INDEX client_tokens_by_client ON client_tokens (client_id, created_at);
CREATE INDEX client_tokens_by_revocation ON client_tokens (revoked_seq);

-- One row: bumped by every change to clients and tokens, in the same transaction.
CREATE TABLE auth_state (
    id   INTEGER PRIMARY KEY NOT NULL CHECK (id = 1),
    seq  INTEGER NOT NULL
) STRICT;
INSERT INTO auth_state (id, seq) VALUES (1, 0);

-- The principal that created a calibration (a client's id, or `config:<name>` for a
-- principal configured on the command line); NULL for calibrations made before
-- principals existed or in the open mode (no client tokens), which only the admin sees
-- once clients are required.
ALTER TABLE calibrations ADD COLUMN owner TEXT;
CREATE INDEX calibrations_by_owner ON calibrations (owner, created_at);

-- The principal a session was opened by (NULL in the open mode and before this).
ALTER TABLE sessions ADD COLUMN client TEXT;
CREATE INDEX sessions_by_calibration ON sessions (calibration_id);

-- Every admin action and every calibration create and delete: who, what, on which
-- object, when, from which address, and the outcome. Entries of changes are written in
-- the change's own transaction; entries of refusals on their own.
CREATE TABLE audit (
    seq             INTEGER PRIMARY KEY AUTOINCREMENT,
    at              TEXT NOT NULL,        -- RFC 3339, UTC
    principal       TEXT,                 -- NULL: the open mode's anonymous client
    principal_name  TEXT,
    action          TEXT NOT NULL,        -- e.g. calibration.create
    object          TEXT,                 -- the id or name acted on
    address         TEXT,                 -- the peer's IP address
    outcome         TEXT NOT NULL,        -- "ok", or the problem code of a refusal
    detail          TEXT                  -- JSON, what the action changed
) STRICT;
CREATE INDEX audit_by_at ON audit (at);
