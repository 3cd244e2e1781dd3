-- The study database (usar serve --study): one schema for SQLite and
-- Postgres, so it is written in the SQL both read: TEXT and BIGINT columns
-- only (times are Unix milliseconds, flags 0 or 1, lists JSON text), text
-- keys made by the server, no autoincrement, no database-specific types.
-- Nothing personal is stored: participants are keyed pseudonyms.

-- One row per participant per study, with the phase they are in.
CREATE TABLE participants (
    study TEXT NOT NULL,
    pseudonym TEXT NOT NULL,
    -- The participant's token for the study's HTTP calls.
    token TEXT NOT NULL UNIQUE,
    phase TEXT NOT NULL,
    arrived_ms BIGINT NOT NULL,
    updated_ms BIGINT NOT NULL,
    quiz_attempts BIGINT NOT NULL DEFAULT 0,
    -- When they entered the lobby (their place in the queue, their deadline).
    lobby_ms BIGINT,
    -- The role picked in the lobby (role policy `lobby`).
    role_pick TEXT,
    -- The browser check's answers (graphics API, latency): JSON.
    device TEXT,
    PRIMARY KEY (study, pseudonym)
);
CREATE INDEX participants_phase ON participants (study, phase, lobby_ms);

-- One row per formed team.
CREATE TABLE teams (
    id TEXT PRIMARY KEY,
    study TEXT NOT NULL,
    condition TEXT NOT NULL,
    -- Which of the study's mission orders, and the missions (JSON list).
    mission_order BIGINT NOT NULL,
    missions TEXT NOT NULL,
    formed_ms BIGINT NOT NULL,
    -- The mission being played (0-based).
    current BIGINT NOT NULL,
    -- playing, survey, done, ended (a teammate dropped), interrupted.
    state TEXT NOT NULL,
    -- The instance that runs the team's sessions.
    instance TEXT NOT NULL
);
CREATE INDEX teams_study ON teams (study, condition);

-- A person's seat in a team. Nobody is in two teams of a study.
CREATE TABLE members (
    team TEXT NOT NULL REFERENCES teams (id),
    seat BIGINT NOT NULL,
    study TEXT NOT NULL,
    pseudonym TEXT NOT NULL,
    -- The resume token of their seat, in every session of the team.
    resume TEXT NOT NULL,
    PRIMARY KEY (team, seat),
    UNIQUE (study, pseudonym)
);

-- One row per mission session a team plays.
CREATE TABLE sessions (
    id TEXT PRIMARY KEY,
    team TEXT NOT NULL REFERENCES teams (id),
    idx BIGINT NOT NULL,
    -- The team code participants join with.
    code TEXT NOT NULL UNIQUE,
    mission TEXT NOT NULL,
    -- running, completed, ended (a teammate dropped, the console ended it),
    -- interrupted (the server stopped during it).
    state TEXT NOT NULL,
    created_ms BIGINT NOT NULL,
    ended_ms BIGINT,
    log_path TEXT NOT NULL,
    -- The log was closed and written to disk (fsync) at its end.
    log_synced BIGINT NOT NULL DEFAULT 0,
    UNIQUE (team, idx)
);

-- How each participant's part ended, with the code they were shown. The
-- key makes a second outcome (and so a second code) impossible.
CREATE TABLE outcomes (
    study TEXT NOT NULL,
    pseudonym TEXT NOT NULL,
    outcome TEXT NOT NULL,
    code TEXT,
    at_ms BIGINT NOT NULL,
    PRIMARY KEY (study, pseudonym)
);

-- The survey answers (JSON object: question id to answer).
CREATE TABLE survey_answers (
    study TEXT NOT NULL,
    pseudonym TEXT NOT NULL,
    answers TEXT NOT NULL,
    at_ms BIGINT NOT NULL,
    PRIMARY KEY (study, pseudonym)
);
