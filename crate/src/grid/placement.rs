//! Where things are put at a reset: the randomization levels of figure 5.3,
//! the collaboration requirement, and the agents' start cells.
//!
//! Everything here reads the building's cells (walls and furniture block,
//! doors and floor do not) and decides on cells in index order, drawing from
//! the episode's generator only, so a layout is a pure function of the
//! config, the scenario and the seed.
//!
//! *Reach.* The part of the building that matters is the walkable
//! components (4-neighbour moves, rubble counted as passable since the
//! engineer can clear it, victims as obstacles) that border the most victims
//! (usually one; a victim in a corridor is bordered from both sides): the
//! agents start in them, and randomized victims, rubble and zones are put in it. A cell
//! outside it (the pocket north of the top-left region's wall, say) can never
//! reach a victim, whoever digs.

use crate::map::{AreaKind, Building, Cell, CellIdx, NO_AREA};

/// Component of each cell under `pass` (`u32::MAX` where `pass` fails) and
/// the size of each component, numbered in order of their first cell.
pub(super) fn components(b: &Building, pass: impl Fn(CellIdx) -> bool) -> (Vec<u32>, Vec<u32>) {
    let n = b.len();
    let mut comp = vec![u32::MAX; n];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for s in 0..n as CellIdx {
        if comp[s as usize] != u32::MAX || !pass(s) {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        comp[s as usize] = id;
        stack.push(s);
        while let Some(c) = stack.pop() {
            size += 1;
            for m in b.neighbours4(c) {
                if comp[m as usize] == u32::MAX && pass(m) {
                    comp[m as usize] = id;
                    stack.push(m);
                }
            }
        }
        sizes.push(size);
    }
    (comp, sizes)
}

/// The components bordering the most of `victims` (a victim borders a
/// component when one of its neighbours is in it), and how many they border.
/// A victim in a corridor can be reached from both sides, so there can be
/// several; when none borders any victim, the largest (the first on a tie).
pub(super) fn bordering_most(
    b: &Building,
    comp: &[u32],
    sizes: &[u32],
    victims: &[CellIdx],
) -> (Vec<u32>, u32) {
    let mut count = vec![0u32; sizes.len()];
    for &v in victims {
        let mut seen: Vec<u32> = b
            .neighbours4(v)
            .map(|m| comp[m as usize])
            .filter(|&k| k != u32::MAX)
            .collect();
        seen.sort_unstable();
        seen.dedup();
        for k in seen {
            count[k as usize] += 1;
        }
    }
    let most = count.iter().copied().max().unwrap_or(0);
    if most == 0 {
        let largest = (0..sizes.len() as u32)
            .max_by(|&x, &y| sizes[x as usize].cmp(&sizes[y as usize]).then(y.cmp(&x)));
        return (largest.into_iter().collect(), 0);
    }
    let ids = (0..sizes.len() as u32)
        .filter(|&k| count[k as usize] == most)
        .collect();
    (ids, most)
}

/// Is cell `c` a room cell a victim may lie on: plain floor of a room?
pub(super) fn room_floor(b: &Building, c: CellIdx) -> bool {
    b.cell(c) == Cell::Floor
        && b.area_of(c) != NO_AREA
        && b.areas[b.area_of(c) as usize].kind == AreaKind::Room
}

/// Victims bordering the cells of `region` (a component id in `comp`).
pub(super) fn borders(b: &Building, comp: &[u32], region: u32, v: CellIdx) -> bool {
    b.neighbours4(v).any(|m| comp[m as usize] == region)
}

/// The cheapest way from the cells of `from` to a cell next to `target`,
/// entering a cell costing `cost(c)` (`None`: impassable); returns the cells
/// of the way, `from`'s excluded, or `None` when there is none. 0-1 costs are
/// expected, so a deque suffices; ties go to the first found in index and
/// neighbour order.
pub(super) fn cheapest_way(
    b: &Building,
    from: &[CellIdx],
    target: CellIdx,
    cost: impl Fn(CellIdx) -> Option<u32>,
) -> Option<Vec<CellIdx>> {
    let n = b.len();
    let mut dist = vec![u32::MAX; n];
    let mut parent = vec![CellIdx::MAX; n];
    let mut queue = std::collections::VecDeque::new();
    for &c in from {
        dist[c as usize] = 0;
        queue.push_back(c);
    }
    let goal: Vec<CellIdx> = b.neighbours4(target).collect();
    // 0-1 costs keep the deque ordered by distance: the first goal popped
    // is a cheapest one.
    let mut best: Option<CellIdx> = None;
    while let Some(c) = queue.pop_front() {
        if goal.contains(&c) {
            best = Some(c);
            break;
        }
        for m in b.neighbours4(c) {
            let Some(w) = cost(m) else { continue };
            let d = dist[c as usize] + w;
            if d < dist[m as usize] {
                dist[m as usize] = d;
                parent[m as usize] = c;
                if w == 0 {
                    queue.push_front(m);
                } else {
                    queue.push_back(m);
                }
            }
        }
    }
    let mut way = Vec::new();
    let mut c = best?;
    while parent[c as usize] != CellIdx::MAX {
        way.push(c);
        c = parent[c as usize];
    }
    Some(way)
}
