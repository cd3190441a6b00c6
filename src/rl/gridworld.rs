//! The grid worlds of GW10, GW20 and KEY: their maps (generated, in the authors' file format)
//! and the compiled transition table the learner runs on.
//!
//! Coordinates are (row, col), row 0 the first line of a map file. A map is one code per cell:
//! 0 free, 1 wall, 2 start, 3 goal, 7 door (passable only with the key), 8 key.

pub const FREE: u8 = 0;
pub const WALL: u8 = 1;
pub const START: u8 = 2;
pub const GOAL: u8 = 3;
pub const DOOR: u8 = 7;
pub const KEY: u8 = 8;

/// Compass moves in action order: up, down, left, right.
const MOVES: [(i32, i32); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];

/// A rectangular map of cell codes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GridMap {
    pub rows: usize,
    pub cols: usize,
    pub cells: Vec<u8>,
}

impl GridMap {
    fn empty(rows: usize, cols: usize) -> Self {
        GridMap {
            rows,
            cols,
            cells: vec![FREE; rows * cols],
        }
    }

    pub fn at(&self, row: usize, col: usize) -> u8 {
        self.cells[row * self.cols + col]
    }

    fn set(&mut self, row: usize, col: usize, code: u8) {
        self.cells[row * self.cols + col] = code;
    }

    /// Parses the authors' format: one line per row, codes separated by whitespace.
    pub fn parse(text: &str) -> Result<Self, String> {
        let rows: Vec<Vec<u8>> = text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .map(|t| t.parse::<u8>().map_err(|e| format!("bad cell {t:?}: {e}")))
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        let cols = rows.first().map_or(0, Vec::len);
        if cols == 0 || rows.iter().any(|r| r.len() != cols) {
            return Err("rows must be non-empty and of equal length".into());
        }
        Ok(GridMap {
            rows: rows.len(),
            cols,
            cells: rows.concat(),
        })
    }

    /// The authors' text format (what `parse` reads).
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        for r in 0..self.rows {
            let line: Vec<String> = (0..self.cols).map(|c| self.at(r, c).to_string()).collect();
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }

    fn start(&self) -> usize {
        self.cells
            .iter()
            .position(|&c| c == START)
            .expect("every generated map has a start cell")
    }

    fn has_key(&self) -> bool {
        self.cells.contains(&KEY)
    }
}

/// GW10 map `index` (0..5): a wall on row `index + 2` over cols 0–5, the door at cols 6–9.
pub fn gw10_map(index: usize) -> GridMap {
    assert!(index < 5, "GW10 has 5 maps");
    let mut m = ten_by_ten();
    for c in 0..6 {
        m.set(index + 2, c, WALL);
    }
    m
}

/// GW20 map `index` (0..18) = door-1 variant + 2·(wall-1 row index) + 6·(wall-2 index), with
/// wall 1 on row 5, 7 or 9 and its door at cols 12–19 (variant 0) or 8–15 (variant 1), and
/// wall 2 on row 14, 12 or 16 (in that order, as the authors' files number them) with its
/// door at cols 8–15.
pub fn gw20_map(index: usize) -> GridMap {
    assert!(index < 18, "GW20 has 18 maps");
    let door1 = [12..20, 8..16][index % 2].clone();
    let row1 = [5, 7, 9][(index / 2) % 3];
    let row2 = [14, 12, 16][index / 6];
    let mut m = GridMap::empty(20, 20);
    for c in 0..20 {
        if !door1.contains(&c) {
            m.set(row1, c, WALL);
        }
        if !(8..16).contains(&c) {
            m.set(row2, c, WALL);
        }
    }
    m.set(0, 0, START);
    for (r, c) in [(18, 19), (19, 18), (19, 19)] {
        m.set(r, c, GOAL);
    }
    m
}

/// KEY map `index` (0..2): wall on row 4 cols 0–5, door cells row 4 cols 6–9, and the 2×2
/// key at rows 2–3, cols 8–9 (map 0) or cols 0–1 (map 1).
pub fn key_map(index: usize) -> GridMap {
    assert!(index < 2, "KEY has 2 maps");
    let mut m = ten_by_ten();
    for c in 0..10 {
        m.set(4, c, if c < 6 { WALL } else { DOOR });
    }
    let c0 = [8, 0][index];
    for r in 2..4 {
        for c in c0..c0 + 2 {
            m.set(r, c, KEY);
        }
    }
    m
}

/// The 10×10 frame shared by GW10 and KEY: start (0,0), goal (8,0), (9,0), (9,1).
fn ten_by_ten() -> GridMap {
    let mut m = GridMap::empty(10, 10);
    m.set(0, 0, START);
    for (r, c) in [(8, 0), (9, 0), (9, 1)] {
        m.set(r, c, GOAL);
    }
    m
}

/// A map compiled for the learner. The agent's position is an "extended cell"
/// `key · rows·cols + row·cols + col` (key ∈ {0, 1}, only 0 on maps without a key), so one
/// table lookup applies walls, edges, doors and picking up the key.
#[derive(Debug, Clone)]
pub struct Dynamics {
    pub rows: usize,
    pub cols: usize,
    /// Number of extended cells: rows·cols, or 2·rows·cols with a key.
    pub n: usize,
    pub start: u16,
    /// `next[4·e + a]`: where action `a` leads from extended cell `e`.
    pub next: Vec<u16>,
    /// `goal[e]`: entering `e` ends the episode with reward 1.
    pub goal: Vec<bool>,
}

impl Dynamics {
    pub fn new(map: &GridMap) -> Self {
        let cells = map.rows * map.cols;
        let layers = if map.has_key() { 2 } else { 1 };
        let n = cells * layers;
        assert!(n <= u16::MAX as usize, "grid too large for u16 cells");
        let mut next = vec![0u16; 4 * n];
        let mut goal = vec![false; n];
        for key in 0..layers {
            for r in 0..map.rows {
                for c in 0..map.cols {
                    let e = key * cells + r * map.cols + c;
                    goal[e] = map.at(r, c) == GOAL;
                    for (a, (dr, dc)) in MOVES.iter().enumerate() {
                        let (nr, nc) = (r as i32 + dr, c as i32 + dc);
                        let inside = nr >= 0
                            && nc >= 0
                            && (nr as usize) < map.rows
                            && (nc as usize) < map.cols;
                        let target = if inside {
                            let (nr, nc) = (nr as usize, nc as usize);
                            match map.at(nr, nc) {
                                WALL => None,
                                DOOR if key == 0 => None,
                                KEY => Some(cells + nr * map.cols + nc),
                                _ => Some(key * cells + nr * map.cols + nc),
                            }
                        } else {
                            None
                        };
                        next[4 * e + a] = target.unwrap_or(e) as u16;
                    }
                }
            }
        }
        Dynamics {
            rows: map.rows,
            cols: map.cols,
            n,
            start: map.start() as u16,
            next,
            goal,
        }
    }

    /// (row, col, key held) of an extended cell.
    pub fn position(&self, e: usize) -> (usize, usize, bool) {
        let cells = self.rows * self.cols;
        let cell = e % cells;
        (cell / self.cols, cell % self.cols, e >= cells)
    }

    /// The extended cell at (row, col) with or without the key.
    pub fn cell(&self, row: usize, col: usize, key: bool) -> usize {
        usize::from(key) * self.rows * self.cols + row * self.cols + col
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const UP: usize = 0;
    const DOWN: usize = 1;
    const LEFT: usize = 2;
    const RIGHT: usize = 3;

    #[test]
    fn walls_and_edges_hold_the_agent() {
        let d = Dynamics::new(&gw10_map(0));
        let s = d.cell(0, 0, false);
        assert_eq!(d.next[4 * s + UP] as usize, s, "top edge");
        assert_eq!(d.next[4 * s + LEFT] as usize, s, "left edge");
        assert_eq!(d.next[4 * s + RIGHT] as usize, d.cell(0, 1, false));
        let above_wall = d.cell(1, 3, false);
        assert_eq!(d.next[4 * above_wall + DOWN] as usize, above_wall, "wall");
        let above_door = d.cell(1, 7, false);
        assert_eq!(
            d.next[4 * above_door + DOWN] as usize,
            d.cell(2, 7, false),
            "door gap"
        );
        let corner = d.cell(9, 9, false);
        assert_eq!(d.next[4 * corner + DOWN] as usize, corner);
        assert_eq!(d.next[4 * corner + RIGHT] as usize, corner);
        assert!(d.goal[d.cell(9, 1, false)] && !d.goal[d.cell(9, 2, false)]);
    }

    #[test]
    fn the_door_opens_only_with_the_key() {
        let d = Dynamics::new(&key_map(0));
        let above_door = d.cell(3, 7, false);
        assert_eq!(d.next[4 * above_door + DOWN] as usize, above_door);
        let with_key = d.cell(3, 7, true);
        assert_eq!(d.next[4 * with_key + DOWN] as usize, d.cell(4, 7, true));
        // Stepping onto a key cell picks the key up.
        let beside_key = d.cell(2, 7, false);
        assert_eq!(d.next[4 * beside_key + RIGHT] as usize, d.cell(2, 8, true));
        // The wall part of row 4 stays a wall even with the key.
        let above_wall = d.cell(3, 2, true);
        assert_eq!(d.next[4 * above_wall + DOWN] as usize, above_wall);
    }

    #[test]
    fn parse_round_trips() {
        let m = gw20_map(7);
        assert_eq!(GridMap::parse(&m.to_text()).unwrap(), m);
        assert!(GridMap::parse("0 1\n0").is_err());
        assert!(GridMap::parse("0 x").is_err());
    }
}
