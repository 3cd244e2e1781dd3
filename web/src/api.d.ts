/**
 * How a mission is configured: a plain object, every key optional. Unknown
 * keys are refused. `Mission.create` and `resolveConfig` throw an `Error`
 * whose message names the field and the allowed values, and whose `field`
 * property is the field. See docs/embedding.md.
 */
export interface MissionConfig {
  /** `solo` (default): the participant plays one role with AI teammates;
   * `play`: hosted play on a server (`team` needed); `watch`: an AI team, a
   * live session or a log; `graph`: the room-graph simulator; `scene`: a
   * still, scripted first-person scene (`scene`). */
  mode?: "solo" | "play" | "watch" | "graph" | "scene";
  /** Mission id: `saturn-a` (default), `saturn-b`, `saturn-c`, `saturn-d`,
   * `training`. Hosted play: the team's, when the server creates it. */
  mission?: string;
  /** The participant's role (solo: `medic` by default; hosted play: any
   * free seat without one). */
  role?: "medic" | "engineer" | "transporter";
  /** Parent seed, an integer from 0 to 2^53 − 1 (drawn from the browser's
   * entropy without one; recorded in the log and in `Mission.config`). */
  seed?: number;
  /** Clock speed × real time, above 0 and at most 1000 (1 by default).
   * Hosted play: whole ticks per 250 ms, for the team's creator. */
  speed?: number;
  /** Solo: who plays the other two seats, `agents` (faux-human planning
   * agents, default) or `random` (random actions). */
  teammates?: "agents" | "random";
  /** Solo: the advisor condition, `on` (default), `off` or `rules`. */
  advisor?: "on" | "off" | "rules";
  /** The projected final score on the HUD (true by default). */
  forecast?: boolean;
  /** Length of the mission in steps (4 a second), planning included: a
   * short practice mission; the mission's own length without one. */
  missionSteps?: number;
  /** Hosted play: whether the team starts with the planning stage. */
  planning?: boolean;
  /** Hosted play: the server's URL (`https://host:port`); the page's own
   * server without one. */
  server?: string;
  /** Hosted play: the team code (1–32 letters, digits, `-`, `_`). */
  team?: string;
  /** Hosted play: the participant's display name (`Player` by default). */
  name?: string;
  /** Graph mode: the region (`right` by default). */
  region?: string;
  /** Watch mode: the id of a live session to follow. */
  session?: string;
  /** Watch mode: the URL of a session log to replay. */
  log?: string;
  /** Hosted play: the protocol version to claim (tests only). */
  protocol?: number;
  /** Hosted play: the seat's resume token as the server issued it (1–128
   * letters, digits, `-`, `_`), used in place of the one the page keeps in
   * `sessionStorage`: a study page hands over the token its server gave the
   * participant, so the page takes that seat, or none. */
  resume?: string;
  /** The views' colours: `standard` (default) or `cb`, a palette people
   * with red-green colour blindness tell apart (roles vermillion, blue,
   * yellow; victim types sky blue, orange, reddish purple). */
  palette?: "standard" | "cb";
  /** Solo mode: the guided tutorial, prompts that advance as the player
   * moves, turns, finds a victim, does the role's action, places a marker
   * and chats once, then free practice (false by default). Without a
   * `mission` it runs on `training`. */
  tutorial?: boolean;
  /** Scene mode (the view's tests and documentation pictures): seat 0 put
   * in front of the mission's first `victim`, `rubble`, `door` or `zone`,
   * or of the teammate in seat 1 (`teammate`),
   * one step before a `signal` plate that reports a victim, or at
   * `"row,col,dir"` (dir 0 north … 3 west); planning is skipped, the
   * teammates stand still and each game key steps the simulator once. */
  scene?: "victim" | "rubble" | "door" | "zone" | "teammate" | "signal" | string;
}

/** Where a mission is in its life (`Mission.state`). */
export type MissionState =
  | "loading" | "ready" | "running" | "paused" | "ended" | "failed" | "destroyed";

/** Victims per type: A (abrasion), B (bone damage), C (critical). */
export interface VictimCounts { A: number; B: number; C: number }

/** How a mission ended (the `end` event, `Mission.summary()`). */
export interface MissionSummary {
  mode: string;
  mission: string | null;
  role: string | null;
  seed: number | null;
  /** `completed`: the clock ran out; `aborted`: ended early (`end()`). */
  reason: "completed" | "aborted" | "interrupted";
  /** The team's final score. */
  score: number;
  evacuated: VictimCounts;
  /** Steps taken (4 a second). */
  steps: number;
  /** Lines of the session log the page holds (0 in hosted play). */
  logLines: number;
}

/** The phase changed. */
export interface PhaseEvent { type: "phase"; phase: "planning" | "mission" | "ended"; step: number }
/** The team's score changed. */
export interface ScoreEvent { type: "score"; score: number; step: number }
/** The team evacuated a victim: the counts so far. */
export interface EvacuatedEvent { type: "evacuated"; evacuated: VictimCounts; step: number }
/** A chat line the participant may read (`to` empty: to everyone). */
export interface ChatEvent {
  type: "chat"; from: string; to: string[]; text: string; step: number; missionTimer: string;
}
/** An advisor's intervention shown to the participant. */
export interface InterventionEvent {
  type: "intervention"; kind: string; content: string; advisor: string; step: number;
  missionTimer: string;
}
/** The mission is over (fired once). */
export interface EndEvent { type: "end"; summary: MissionSummary }

/** Any event a mission fires. */
export type MissionEvent =
  | PhaseEvent | ScoreEvent | EvacuatedEvent | ChatEvent | InterventionEvent | EndEvent;
/** The names `Mission.on` takes. */
export type MissionEventName = MissionEvent["type"];

/**
 * What the participant may know at one tick (usar_core::trial::PlayerFrame):
 * the fields most pages read are typed; the observation is the compact
 * layout of docs/session-log.md.
 */
export interface PlayerFrame {
  seat: number;
  role: "medic" | "engineer" | "transporter";
  step: number;
  phase: "planning" | "mission" | "ended";
  planning_steps: number;
  total_steps: number;
  score: number;
  evacuated: VictimCounts;
  blackout: boolean;
  cell: number;
  dir: string;
  carrying: number | null;
  obs: unknown;
  events: unknown[];
  chat: { step: number; mission_timer: string; sender: string; addressees: string[]; text: string }[];
  interventions: { id: string; type: string; content: string; mission_timer: string }[];
}
