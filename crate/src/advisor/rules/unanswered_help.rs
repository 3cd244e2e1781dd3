//! A request for help nobody answered.
//!
//! Two kinds of request are watched. An open request on the AI teammates'
//! board (gather, need medic, clear rubble, trapped, hold door, move victim)
//! that nobody claimed and that no teammate who could serve it came near
//! (within [`ANSWER_RADIUS`] of the cell it is about); and a person's
//! quick-chat request for help ("need medic at my marker", "rubble here,
//! need engineer", …) that no teammate answered, by coming within
//! [`ANSWER_RADIUS`] of the requester, by saying "on my way" or by
//! accepting one of the requester's requests on the board. After
//! [`UNANSWERED_STEPS`] the rule addresses the teammate best placed to
//! answer: the medic for a call for the medic, the engineer for rubble and
//! for a trapped player, otherwise the nearest teammate who is not carrying
//! a victim. Its directive is the same request again, on behalf of the
//! requester and addressed to that teammate. A call about a victim that no
//! longer needs it (stabilized, or no longer lying there to be carried) is
//! left alone, whoever answered it.
//!
//! A quick chat that the AI teammates' board also carries (a person's quick
//! chat is posted there as the requests it stands for) is watched on the
//! board only, so one request is one subject: the id of the request on the
//! board (the oldest of its copies, as a directive posts a copy), or the
//! chat line's step and sender.

use super::{dist2, metres, nearest_seat, place, seat_of, title};
use crate::advisor::{Candidate, InterventionType, Rule};
use crate::agents::{Board, MsgKind, QuickChat, Request};
use crate::grid::{GridSim, HZ, VictimState, VictimStatus};
use crate::log::PlayerKind;
use crate::map::{AreaIdx, CellIdx};
use crate::role::Role;
use crate::trial::{AdvisorContext, Directive};
use std::collections::{BTreeMap, BTreeSet};

/// How long a request waits for an answer before the advisor steps in
/// (30 s: long enough for a teammate to finish what it was doing and say so).
pub const UNANSWERED_STEPS: u32 = 30 * HZ;

/// A teammate this close (cells) to the requester, or to what the request is
/// about, is taken to be answering it (3 cells: within reach of a victim
/// or of a trapped player's rubble).
pub const ANSWER_RADIUS: u32 = 3;

/// How far (cells) from a person a quick chat's victim or rubble may lie
/// (8, as far as "my marker" reaches when the AI teammates read one).
pub const REQUEST_REACH: u32 = 8;

/// How long a person's quick-chat request is watched (5 min, as long as a
/// request stays on the AI teammates' board).
pub const LINE_TTL_STEPS: u32 = 300 * HZ;

/// Chat-line subjects have the top bit set, so they never equal a request id.
const LINE_SUBJECT: u32 = 1 << 31;

/// A board request and its copies: sender, kind ([`help_code`]) and cell.
type Key = (u8, Option<u8>, CellIdx);

/// A person's quick-chat request being watched.
#[derive(Debug)]
struct Line {
    /// The request it stands for, placed where the sender was when sending it.
    kind: MsgKind,
    /// The victim it is about (index), when there is one.
    victim: Option<u16>,
    /// The rubble it is about, when there is some.
    rubble: Option<CellIdx>,
    answered: bool,
}

#[derive(Debug, Default)]
pub struct UnansweredHelp {
    /// Board requests (by sender, kind and cell, so that every copy is one)
    /// a teammate who could serve them came near.
    answered: BTreeSet<Key>,
    /// People's quick-chat requests, by (step sent, sender's seat).
    lines: BTreeMap<(u32, usize), Line>,
}

/// Which request for help this is (one the rule watches), if it is one.
fn help_code(kind: &MsgKind) -> Option<u8> {
    Some(match kind {
        MsgKind::Gather { .. } => 0,
        MsgKind::NeedMedic { .. } => 1,
        MsgKind::ClearRubble { .. } => 2,
        MsgKind::Trapped { .. } => 3,
        MsgKind::HoldDoor { .. } => 4,
        MsgKind::MoveVictim { .. } => 5,
        _ => return None,
    })
}

fn is_help(kind: &MsgKind) -> bool {
    help_code(kind).is_some()
}

/// The cell and room a request is about.
fn about(kind: &MsgKind) -> (CellIdx, AreaIdx) {
    match *kind {
        MsgKind::Gather { victim, room }
        | MsgKind::NeedMedic { victim, room, .. }
        | MsgKind::MoveVictim { victim, room, .. } => (victim, room),
        MsgKind::ClearRubble { target, room, .. } => (target, room),
        MsgKind::Trapped { cell, room, .. } => (cell, room),
        MsgKind::HoldDoor { door, room } => (door, room),
        _ => (0, 0),
    }
}

/// The role a request needs, if only one role can serve it.
fn needs(kind: &MsgKind) -> Option<Role> {
    match kind {
        MsgKind::NeedMedic { .. } => Some(Role::Medic),
        MsgKind::ClearRubble { .. } | MsgKind::Trapped { .. } => Some(Role::Engineer),
        _ => None,
    }
}

/// Can seat `i` serve a request of `kind` from seat `from`?
fn serves(sim: &GridSim, kind: &MsgKind, from: usize, i: usize) -> bool {
    let a = &sim.agents()[i];
    i != from
        && match needs(kind) {
            Some(role) => a.role == role,
            None => a.carrying.is_none(),
        }
}

/// The teammate best placed to answer a request of `kind` from `from` about `cell`.
fn receiver(sim: &GridSim, kind: &MsgKind, from: usize, cell: CellIdx) -> Option<usize> {
    match needs(kind) {
        Some(role) => seat_of(sim, role).filter(|&s| s != from),
        None => nearest_seat(sim, cell, |i| serves(sim, kind, from, i)),
    }
}

/// Is a teammate who could serve the request within [`ANSWER_RADIUS`] of `cell`?
fn served_near(sim: &GridSim, kind: &MsgKind, from: usize, cell: CellIdx) -> bool {
    (0..sim.agents().len()).any(|i| {
        serves(sim, kind, from, i)
            && dist2(sim, sim.agents()[i].cell, cell) <= ANSWER_RADIUS * ANSWER_RADIUS
    })
}

/// The victim a request is about no longer needs it: a call to a victim
/// (gather, need medic) once the victim lying there is stabilized, a call
/// for a carrier once no stabilized victim lies there. (Copies of a request
/// a directive posted stay on the board after the request was served.)
fn served(sim: &GridSim, kind: &MsgKind) -> bool {
    let at = |c: CellIdx| sim.victim_at(c).map(|v| sim.victims()[v as usize].state);
    match *kind {
        MsgKind::Gather { victim, .. } | MsgKind::NeedMedic { victim, .. } => {
            at(victim).is_some_and(|s| s != VictimState::Unstabilized)
        }
        MsgKind::MoveVictim { victim, .. } => at(victim) != Some(VictimState::Stabilized),
        _ => false,
    }
}

/// The request in words, from the receiver's side.
fn clause(sim: &GridSim, kind: &MsgKind, from: usize, room: &str) -> String {
    let who = sim.agents()[from].role.name();
    match kind {
        MsgKind::Gather { .. } => {
            format!("the {who} needs a second player at a critical victim in {room}")
        }
        MsgKind::NeedMedic { critical, .. } => {
            let victim = if *critical {
                "a critical victim"
            } else {
                "a victim"
            };
            format!("the {who} needs the medic at {victim} in {room}")
        }
        MsgKind::ClearRubble { .. } => format!("the {who} needs rubble cleared in {room}"),
        MsgKind::Trapped { .. } => format!("the {who} is trapped in {room}"),
        MsgKind::HoldDoor { .. } => {
            format!("the {who} needs someone to hold the door of {room}")
        }
        MsgKind::MoveVictim { .. } => {
            format!("the {who} has a stabilized victim in {room} ready to be carried")
        }
        _ => format!("the {who} asked for help in {room}"),
    }
}

/// The name of a room for advice.
fn room_name(sim: &GridSim, cell: CellIdx, room: AreaIdx) -> String {
    sim.building()
        .areas
        .get(room as usize)
        .map_or_else(|| place(sim, cell).1, |a| a.id.clone())
}

/// The nearest victim to `cell` within [`REQUEST_REACH`] that `pick` accepts.
fn nearest_victim(
    sim: &GridSim,
    cell: CellIdx,
    pick: impl Fn(&VictimStatus) -> bool,
) -> Option<(u16, CellIdx)> {
    sim.victims()
        .iter()
        .enumerate()
        .filter(|(_, v)| pick(v))
        .filter_map(|(i, v)| v.cell.map(|c| (i as u16, c)))
        .filter(|&(_, c)| dist2(sim, c, cell) <= REQUEST_REACH * REQUEST_REACH)
        .min_by_key(|&(i, c)| (dist2(sim, c, cell), i))
}

/// Rubble cells within `r` of `cell`, nearest first.
fn rubble_near(sim: &GridSim, cell: CellIdx, r: u32) -> Vec<CellIdx> {
    let mut cells: Vec<CellIdx> = sim
        .rubble()
        .iter()
        .enumerate()
        .filter(|&(_, &h)| h > 0)
        .map(|(c, _)| c as CellIdx)
        .filter(|&c| dist2(sim, c, cell) <= r * r)
        .collect();
    cells.sort_by_key(|&c| (dist2(sim, c, cell), c));
    cells
}

/// The request a person's quick chat stands for, placed from where they
/// stand (the victim or rubble nearest them, else their own cell). `None`:
/// not a request for help.
fn line_request(sim: &GridSim, seat: usize, q: &QuickChat) -> Option<Line> {
    let a = &sim.agents()[seat];
    let here = a.cell;
    let room_of = |c: CellIdx| place(sim, c).0;
    let unstabilized = |v: &VictimStatus| v.state == VictimState::Unstabilized;
    let mut line = Line {
        kind: MsgKind::Evacuating,
        victim: None,
        rubble: None,
        answered: false,
    };
    let mut victim = |found: Option<(u16, CellIdx)>| match found {
        Some((i, c)) => {
            line.victim = Some(i);
            c
        }
        None => here,
    };
    let kind = match q {
        QuickChat::NeedMedic => {
            let cell = victim(nearest_victim(sim, here, unstabilized));
            MsgKind::NeedMedic {
                victim: cell,
                room: room_of(cell),
                critical: sim
                    .victim_at(cell)
                    .is_some_and(|i| sim.victims()[i as usize].victim_type.is_critical()),
            }
        }
        QuickChat::CriticalHere => {
            let critical = |v: &VictimStatus| unstabilized(v) && v.victim_type.is_critical();
            let cell = victim(nearest_victim(sim, here, critical));
            let room = room_of(cell);
            if a.role == Role::Medic {
                MsgKind::Gather { victim: cell, room }
            } else {
                MsgKind::NeedMedic {
                    victim: cell,
                    room,
                    critical: true,
                }
            }
        }
        QuickChat::NeedCarrier => {
            let stabilized = |v: &VictimStatus| v.state == VictimState::Stabilized;
            let cell = victim(nearest_victim(sim, here, stabilized));
            MsgKind::MoveVictim {
                victim: cell,
                room: room_of(cell),
                victim_type: sim
                    .victim_at(cell)
                    .map(|i| sim.victims()[i as usize].victim_type),
            }
        }
        QuickChat::NeedEngineer => {
            let found = rubble_near(sim, here, REQUEST_REACH).first().copied();
            line.rubble = found;
            let target = found.unwrap_or(here);
            MsgKind::ClearRubble {
                target,
                room: room_of(target),
                value: 20,
            }
        }
        QuickChat::Trapped => {
            let mut rubble = rubble_near(sim, here, 6);
            rubble.truncate(12);
            MsgKind::Trapped {
                cell: here,
                room: room_of(here),
                value: 40,
                rubble,
            }
        }
        QuickChat::ClearingRubble { .. } | QuickChat::Evacuating | QuickChat::OnMyWay => {
            return None;
        }
    };
    line.kind = kind;
    Some(line)
}

impl Line {
    /// The request no longer stands: its victim was stabilized (or carried
    /// off), or its rubble is gone.
    fn moot(&self, sim: &GridSim) -> bool {
        let victim = self.victim.and_then(|i| sim.victims().get(i as usize));
        let gone = self.rubble.is_some_and(|c| sim.rubble()[c as usize] == 0);
        gone || match &self.kind {
            MsgKind::NeedMedic { .. } | MsgKind::Gather { .. } => {
                victim.is_some_and(|v| v.state != VictimState::Unstabilized)
            }
            MsgKind::MoveVictim { .. } => {
                victim.is_some_and(|v| v.state != VictimState::Stabilized || v.cell.is_none())
            }
            _ => false,
        }
    }
}

impl UnansweredHelp {
    /// The board's open help requests, copies merged: for each (sender, kind,
    /// cell), the oldest copy and whether any copy was claimed.
    fn board_requests(board: &Board) -> BTreeMap<Key, (&Request, bool)> {
        let mut out: BTreeMap<Key, (&Request, bool)> = BTreeMap::new();
        let mut requests: Vec<&Request> = board
            .requests()
            .iter()
            .filter(|r| is_help(&r.msg.kind))
            .collect();
        requests.sort_by_key(|r| r.msg.id);
        for r in requests {
            let key = (r.msg.from, help_code(&r.msg.kind), r.cell());
            let claimed = r.claimed_by.is_some();
            out.entry(key).or_insert((r, false)).1 |= claimed;
        }
        out
    }

    fn check_board(&mut self, ctx: &AdvisorContext<'_>, board: &Board, out: &mut Vec<Candidate>) {
        let sim = ctx.sim;
        let step = sim.step_count();
        let open = Self::board_requests(board);
        self.answered.retain(|key| open.contains_key(key));
        for (key, &(r, claimed)) in &open {
            let (id, from, kind) = (r.msg.id, r.msg.from as usize, &r.msg.kind);
            if claimed || from >= sim.agents().len() || served(sim, kind) {
                continue;
            }
            let (cell, room) = about(kind);
            if served_near(sim, kind, from, cell) {
                self.answered.insert(*key);
            }
            let waited = step.saturating_sub(r.msg.step);
            if self.answered.contains(key) || waited < UNANSWERED_STEPS {
                continue;
            }
            let Some(to) = receiver(sim, kind, from, cell) else {
                continue;
            };
            let room = room_name(sim, cell, room);
            out.push(candidate(
                sim,
                id,
                from,
                to,
                kind.clone(),
                cell,
                &room,
                waited,
                &format!("request {id} on the board"),
            ));
        }
    }

    fn check_chat(&mut self, ctx: &AdvisorContext<'_>, out: &mut Vec<Candidate>) {
        let sim = ctx.sim;
        let step = sim.step_count();
        let seat_of_sender = |sender: &str| {
            ctx.players
                .iter()
                .position(|p| p.participant_id == sender)
                .filter(|&s| s < sim.agents().len())
        };
        for line in ctx.chat {
            let Some(seat) = seat_of_sender(&line.sender) else {
                continue;
            };
            let Some(q) = QuickChat::parse(&line.text) else {
                continue;
            };
            if q == QuickChat::OnMyWay {
                for ((_, s), l) in &mut self.lines {
                    if *s != seat {
                        l.answered = true;
                    }
                }
                continue;
            }
            if ctx.players[seat].kind != PlayerKind::Human {
                continue;
            }
            if let Some(l) = line_request(sim, seat, &q) {
                self.lines.insert((line.step, seat), l);
            }
        }
        if let Some(board) = ctx.board {
            // A line the board carries is watched there; an accepted request
            // of the sender answers its lines.
            let posted: Vec<(u32, usize)> = board
                .requests()
                .iter()
                .map(|r| &r.msg)
                .chain(board.delivered())
                .filter(|m| is_help(&m.kind))
                .map(|m| (m.step, m.from as usize))
                .collect();
            self.lines.retain(|k, _| !posted.contains(k));
            for m in board.delivered() {
                if let MsgKind::Accept { request } = m.kind
                    && let Some(r) = board.requests().iter().find(|r| r.msg.id == request)
                {
                    for ((_, s), l) in &mut self.lines {
                        if *s == r.msg.from as usize && *s != m.from as usize {
                            l.answered = true;
                        }
                    }
                }
            }
        }
        self.lines
            .retain(|&(at, _), l| at + LINE_TTL_STEPS > step && !l.moot(sim));
        for (&(at, from), l) in &mut self.lines {
            if served_near(sim, &l.kind, from, sim.agents()[from].cell) {
                l.answered = true;
            }
            let waited = step.saturating_sub(at);
            if l.answered || waited < UNANSWERED_STEPS {
                continue;
            }
            let (cell, room) = about(&l.kind);
            let Some(to) = receiver(sim, &l.kind, from, cell) else {
                continue;
            };
            let room = room_name(sim, cell, room);
            let subject = LINE_SUBJECT | (at << 2) | from as u32;
            out.push(candidate(
                sim,
                subject,
                from,
                to,
                l.kind.clone(),
                cell,
                &room,
                waited,
                &format!("a quick chat at step {at}"),
            ));
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn candidate(
    sim: &GridSim,
    subject: u32,
    from: usize,
    to: usize,
    kind: MsgKind,
    cell: CellIdx,
    room: &str,
    waited: u32,
    source: &str,
) -> Candidate {
    let dist = metres(sim, sim.agents()[to].cell, cell);
    Candidate {
        kind: InterventionType::UnansweredHelp,
        receivers: vec![to],
        subject,
        content: format!(
            "{}, {} and nobody has answered for {} s: it is {dist} m from you.",
            title(sim.agents()[to].role),
            clause(sim, &kind, from, room),
            waited / HZ
        ),
        explanation: format!(
            "{source} from the {} has had no answer for {} s",
            sim.agents()[from].role.name(),
            waited / HZ
        ),
        directive: Some(Directive {
            on_behalf: from,
            to: Some(to),
            kind,
        }),
    }
}

impl Rule for UnansweredHelp {
    fn kind(&self) -> InterventionType {
        InterventionType::UnansweredHelp
    }

    fn check(&mut self, ctx: &AdvisorContext<'_>) -> Vec<Candidate> {
        let mut out = Vec::new();
        match ctx.board {
            Some(board) => self.check_board(ctx, board, &mut out),
            None => self.answered.clear(),
        }
        self.check_chat(ctx, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advisor::rules::testing::Harness;
    use crate::grid::{Action, Dir};
    use crate::log::{ChatData, PlayerSpec};

    const MAP: [&str; 5] = [
        "############",
        "#..........#",
        "#......2...#",
        "#..........#",
        "############",
    ];

    /// A board holding `kind` from seat `from`, posted at step 0.
    fn board_with(from: u8, kind: MsgKind) -> Board {
        let mut board = Board::default();
        board.relay(from, None, 0, kind);
        board.deliver(1);
        board
    }

    fn need_medic(h: &Harness) -> MsgKind {
        MsgKind::NeedMedic {
            victim: h.at(1, 1),
            room: 0,
            critical: false,
        }
    }

    #[test]
    fn reminds_the_medic_of_a_call_nobody_took() {
        let mut h = Harness::new(&MAP);
        h.poses([(3, 10, Dir::West), (1, 2, Dir::West), (3, 5, Dir::North)]);
        let board = board_with(1, need_medic(&h));
        let mut rule = UnansweredHelp::default();
        assert!(
            h.idle_with_board(UNANSWERED_STEPS - 1, &mut rule, &board)
                .is_empty()
        );
        let got = h.idle_with_board(1, &mut rule, &board);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![0]);
        assert_eq!(c.subject, board.requests()[0].msg.id);
        assert!(
            c.content.starts_with(
                "Medic, the engineer needs the medic at a victim in room and nobody has \
                 answered for 30 s"
            ),
            "{}",
            c.content
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (1, Some(0)));
        assert_eq!(d.kind, need_medic(&h));
    }

    #[test]
    fn a_relayed_copy_is_the_same_request() {
        let mut h = Harness::new(&MAP);
        h.poses([(3, 10, Dir::West), (1, 2, Dir::West), (3, 5, Dir::North)]);
        let mut board = Board::default();
        board.relay(1, None, 0, need_medic(&h));
        board.relay(1, Some(0), 0, need_medic(&h));
        board.deliver(1);
        assert_eq!(board.requests().len(), 2);
        let first = board.requests()[0].msg.id.min(board.requests()[1].msg.id);
        let mut rule = UnansweredHelp::default();
        let got = h.idle_with_board(UNANSWERED_STEPS, &mut rule, &board);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].subject, first);
        // A claim of the copy answers both.
        board.relay(0, None, 2, MsgKind::Accept { request: first + 1 });
        board.deliver(3);
        assert!(h.idle_with_board(10, &mut rule, &board).is_empty());
    }

    #[test]
    fn rubble_goes_to_the_engineer_and_a_victim_to_the_nearest_free_teammate() {
        let mut h = Harness::new(&MAP);
        // Transporter next to the rubble, engineer far.
        h.poses([(1, 1, Dir::East), (3, 10, Dir::West), (2, 5, Dir::East)]);
        let clear = MsgKind::ClearRubble {
            target: h.at(2, 7),
            room: 0,
            value: 20,
        };
        let board = board_with(0, clear.clone());
        let mut rule = UnansweredHelp::default();
        let got = h.idle_with_board(UNANSWERED_STEPS, &mut rule, &board);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![1]);
        assert!(got[0].content.contains("needs rubble cleared"));
        assert_eq!(got[0].directive.as_ref().unwrap().kind, clear);

        // The medic stabilized a victim and asks for a carrier.
        let carried = |engineer: (usize, usize)| {
            let mut h = Harness::new(&[
                "############",
                "#.A........#",
                "#......2...#",
                "#..........#",
                "############",
            ]);
            let (r, c) = engineer;
            h.poses([(1, 1, Dir::East), (r, c, Dir::West), (3, 10, Dir::West)]);
            h.step([Action::Toggle, Action::Still, Action::Still]);
            h
        };
        let mut h = carried((1, 4));
        let carry = MsgKind::MoveVictim {
            victim: h.at(1, 2),
            room: 0,
            victim_type: Some(crate::map::VictimType::A),
        };
        let board = board_with(0, carry);
        let mut rule = UnansweredHelp::default();
        let got = h.idle_with_board(UNANSWERED_STEPS + 3, &mut rule, &board);
        // The engineer is within reach: that is an answer.
        assert!(got.is_empty(), "{got:?}");
        let mut h = carried((1, 8));
        let got = h.idle_with_board(UNANSWERED_STEPS - 1, &mut UnansweredHelp::default(), &board);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].receivers, vec![1]);
        let d = got[0].directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (0, Some(1)));
        assert!(matches!(d.kind, MsgKind::MoveVictim { .. }));
        // Once nobody lies there (carried off), the call is served.
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (1, 8, Dir::West), (3, 10, Dir::West)]);
        let got = h.idle_with_board(2 * UNANSWERED_STEPS, &mut UnansweredHelp::default(), &board);
        assert!(got.is_empty(), "{got:?}");
    }

    #[test]
    fn quiet_when_claimed_or_when_the_medic_is_there() {
        let mut h = Harness::new(&MAP);
        h.poses([(3, 10, Dir::West), (1, 2, Dir::West), (3, 5, Dir::North)]);
        let mut board = board_with(1, need_medic(&h));
        let id = board.requests()[0].msg.id;
        board.relay(0, None, 1, MsgKind::Accept { request: id });
        board.deliver(2);
        let mut rule = UnansweredHelp::default();
        assert!(
            h.idle_with_board(2 * UNANSWERED_STEPS, &mut rule, &board)
                .is_empty()
        );

        let mut h = Harness::new(&MAP);
        h.poses([(2, 3, Dir::West), (1, 2, Dir::West), (3, 5, Dir::North)]);
        let board = board_with(1, need_medic(&h));
        let mut rule = UnansweredHelp::default();
        assert!(
            h.idle_with_board(2 * UNANSWERED_STEPS, &mut rule, &board)
                .is_empty()
        );
    }

    /// Seat 2 is a person who sent `text` at step 0.
    fn person_says(h: &mut Harness, text: &str) {
        h.players[2] = PlayerSpec::new(PlayerKind::Human, "alice");
        let total = h.sim.total_steps();
        h.chat = vec![ChatData::new(0, total, "alice", Vec::new(), text)];
    }

    #[test]
    fn a_persons_quick_chat_nobody_answered_goes_to_the_role_it_needs() {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (3, 10, Dir::West), (2, 5, Dir::East)]);
        person_says(&mut h, "/engineer");
        let mut rule = UnansweredHelp::default();
        assert!(h.idle(UNANSWERED_STEPS - 1, &mut rule).is_empty());
        let got = h.idle(1, &mut rule);
        assert_eq!(got.len(), 1, "{got:?}");
        let c = &got[0];
        assert_eq!(c.receivers, vec![1]);
        assert_eq!(c.subject, LINE_SUBJECT | 2);
        assert!(
            c.content
                .starts_with("Engineer, the transporter needs rubble cleared in room"),
            "{}",
            c.content
        );
        let d = c.directive.as_ref().unwrap();
        assert_eq!((d.on_behalf, d.to), (2, Some(1)));
        assert!(
            matches!(d.kind, MsgKind::ClearRubble { target, .. } if target == h.at(2, 7)),
            "{:?}",
            d.kind
        );
    }

    #[test]
    fn quiet_when_someone_says_on_my_way_or_the_line_is_not_a_persons() {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (3, 10, Dir::West), (2, 5, Dir::East)]);
        person_says(&mut h, "rubble here, need engineer");
        let mut rule = UnansweredHelp::default();
        assert!(h.idle(10, &mut rule).is_empty());
        let total = h.sim.total_steps();
        h.chat = vec![ChatData::new(
            10,
            total,
            "engineer-1",
            Vec::new(),
            "on my way",
        )];
        assert!(h.idle(2 * UNANSWERED_STEPS, &mut rule).is_empty());

        // The same line from an AI teammate is its own request on the board.
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (3, 10, Dir::West), (2, 5, Dir::East)]);
        let total = h.sim.total_steps();
        h.chat = vec![ChatData::new(
            0,
            total,
            "transporter-2",
            Vec::new(),
            "/engineer",
        )];
        let mut rule = UnansweredHelp::default();
        assert!(h.idle(2 * UNANSWERED_STEPS, &mut rule).is_empty());
    }

    #[test]
    fn a_quick_chat_the_board_carries_is_watched_on_the_board() {
        let mut h = Harness::new(&MAP);
        h.poses([(1, 1, Dir::East), (3, 10, Dir::West), (2, 5, Dir::East)]);
        person_says(&mut h, "/engineer");
        // As `Team::quick_chat` posts it.
        let board = board_with(
            2,
            MsgKind::ClearRubble {
                target: h.at(2, 7),
                room: 0,
                value: 20,
            },
        );
        let mut rule = UnansweredHelp::default();
        let got = h.idle_with_board(UNANSWERED_STEPS, &mut rule, &board);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].subject, board.requests()[0].msg.id);
    }
}
