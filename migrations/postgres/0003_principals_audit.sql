-- See SQLite's migration 0006: clients as stored principals, calibration owners,
-- session clients and the audit log.
CREATE TABLE clients (
    id          TEXT COLLATE "C" PRIMARY KEY,
    name        TEXT COLLATE "C" NOT NULL UNIQUE,
    scope       TEXT NOT NULL CHECK (scope IN ('admin', 'client')),
    created_at  TEXT COLLATE "C" NOT NULL,
    deleted_at  TEXT COLLATE "C"
);

CREATE TABLE client_tokens (
    id           TEXT COLLATE "C" PRIMARY KEY,
    client_id    TEXT COLLATE "C" NOT NULL REFERENCES clients (id),
    hash         TEXT COLLATE "C" NOT NULL UNIQUE,
    created_at   TEXT COLLATE "C" NOT NULL,
    revoked_at   TEXT COLLATE "C",
    revoked_seq  BIGINT
);
CREATE INDEX client_tokens_by_client ON client_tokens (client_id, created_at);
CREATE INDEX client_tokens_by_revocation ON client_tokens (revoked_seq);

CREATE TABLE auth_state (
    id   INTEGER PRIMARY KEY CHECK (id = 1),
    seq  BIGINT NOT NULL
);
INSERT INTO auth_state (id, seq) VALUES (1, 0);

ALTER TABLE calibrations ADD COLUMN owner TEXT COLLATE "C";
CREATE INDEX calibrations_by_owner ON calibrations (owner, created_at);

ALTER TABLE sessions ADD COLUMN client TEXT COLLATE "C";
CREATE INDEX sessions_by_calibration ON sessions (calibration_id);

CREATE TABLE audit (
    seq             BIGSERIAL PRIMARY KEY,
    at              TEXT COLLATE "C" NOT NULL,
    principal       TEXT COLLATE "C",
    principal_name  TEXT COLLATE "C",
    action          TEXT COLLATE "C" NOT NULL,
    object          TEXT COLLATE "C",
    address         TEXT,
    outcome         TEXT COLLATE "C" NOT NULL,
    detail          TEXT
);
CREATE INDEX audit_by_at ON audit (at);
