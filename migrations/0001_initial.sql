-- The history of every study. Times are Unix milliseconds (UTC); θ is a JSON array of numbers.

CREATE TABLE studies (
    id             INTEGER PRIMARY KEY,
    name           TEXT    NOT NULL UNIQUE,
    -- The creation request with every default filled in, as canonical JSON: an identical
    -- create compares equal to it.
    spec           TEXT    NOT NULL,
    -- Kept in step with the observations table, so /observe answers n without counting.
    n_observations INTEGER NOT NULL DEFAULT 0,
    created_at     INTEGER NOT NULL
);

CREATE TABLE trials (
    id               INTEGER PRIMARY KEY,
    study_id         INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    theta            TEXT    NOT NULL,
    tau              INTEGER NOT NULL,
    -- 'expired' is not stored: a pending trial whose lease has passed is expired.
    state            TEXT    NOT NULL CHECK (state IN ('queued', 'pending', 'complete', 'abandoned', 'failed')),
    phase            TEXT    NOT NULL CHECK (phase IN ('initial', 'model', 'user')),
    acquisition      REAL,
    tag              TEXT,
    worker           TEXT,
    lease_seconds    INTEGER NOT NULL,
    lease_expires_at INTEGER,
    reason           TEXT,
    created_at       INTEGER NOT NULL,
    updated_at       INTEGER NOT NULL
);
CREATE INDEX trials_by_study ON trials (study_id, id);
CREATE INDEX trials_by_worker ON trials (study_id, worker, state);

CREATE TABLE observations (
    id         INTEGER PRIMARY KEY,
    study_id   INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    trial_id   INTEGER REFERENCES trials (id) ON DELETE CASCADE,
    -- The study's observation count right after this one was stored.
    seq        INTEGER NOT NULL,
    theta      TEXT    NOT NULL,
    tau        INTEGER NOT NULL,
    y          REAL    NOT NULL,
    y_var      REAL,
    created_at INTEGER NOT NULL
);
CREATE INDEX observations_by_study ON observations (study_id, id);
-- One result per budget and trial; imports (no trial) are replicates and may repeat.
CREATE UNIQUE INDEX observations_by_trial ON observations (trial_id, tau) WHERE trial_id IS NOT NULL;

CREATE TABLE fits (
    id        INTEGER PRIMARY KEY,
    study_id  INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    fit       TEXT    NOT NULL,
    fitted_at INTEGER NOT NULL
);
CREATE INDEX fits_by_study ON fits (study_id, id);

-- Answers of successful requests that carried an Idempotency-Key, kept 24 h.
CREATE TABLE idempotency (
    route      TEXT    NOT NULL,
    key        TEXT    NOT NULL,
    request    TEXT    NOT NULL,
    status     INTEGER NOT NULL,
    response   TEXT    NOT NULL,
    created_at INTEGER NOT NULL,
    PRIMARY KEY (route, key)
);
CREATE INDEX idempotency_by_age ON idempotency (created_at);
