-- Answers of writes sent with an `Idempotency-Key`, stored in the write's own
-- transaction, so a retry with the same key and request gets the same answer from any
-- server, after a crash too. The key itself is not stored: `key_hash` is the SHA-256
-- of the principal and the key, and the answer is sealed (ChaCha20-Poly1305) with a
-- key derived from them, so the table holds no token or personal data readable
-- without the client's key. `fingerprint` is the SHA-256 of the request (method,
-- path, body): the same key with another request is refused. `object` names the
-- calibration the answer is about, so erasing a user erases its answers too.
CREATE TABLE idempotency (
    key_hash     TEXT PRIMARY KEY NOT NULL,
    fingerprint  TEXT NOT NULL,
    status       INTEGER NOT NULL,
    nonce        BLOB NOT NULL,
    sealed       BLOB NOT NULL,
    object       TEXT,
    created_at   TEXT NOT NULL,
    expires_at   TEXT NOT NULL
) STRICT;
CREATE INDEX idempotency_by_expiry ON idempotency (expires_at);
CREATE INDEX idempotency_by_object ON idempotency (object);
