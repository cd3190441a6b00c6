-- The model's recommendation each time the model changed (new observations or a refit), so
-- the dashboard can draw the path θ* took. The cost spent at that point is the cumulative cost
-- of the first n observations.

CREATE TABLE recommendations (
    id         INTEGER PRIMARY KEY,
    study_id   INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    -- Observations in the model when it recommended this.
    n          INTEGER NOT NULL,
    theta      TEXT    NOT NULL,
    mean       REAL    NOT NULL,
    std        REAL,
    created_at INTEGER NOT NULL
);
CREATE INDEX recommendations_by_study ON recommendations (study_id, id);
