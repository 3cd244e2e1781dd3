//! Pictures of the maps (`usar maps render`): a mission on a region drawn
//! as a PNG, for documents and for checking a conversion by eye. Unrelated to
//! the browser client's wgpu renderer (`web/`).
//!
//! The map is one square of `scale` pixels per 1 m cell (grid row 0, the
//! smallest Minecraft z, at the top; column 0, the smallest x, at the left),
//! followed by a legend strip. The colours are listed in `maps/README.md`
//! ("Pictures"). Text (room ids, legend) uses a built-in 3x5 pixel font, so no
//! font files are needed.

use anyhow::{Context, Result, bail};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{Rgb, RgbImage};
use std::io::Write;
use std::path::Path;
use usar_core::catalog::{Catalog, Scenario};
use usar_core::map::{
    AreaIdx, AreaKind, Building, Cell, CellIdx, Mission, MissionEvent, NO_AREA, VictimType,
};

/// Pixels per cell when `--scale` is not given.
pub const DEFAULT_SCALE: u32 = 8;
/// Largest accepted `--scale` (the full map is then 4448 x 2432 pixels plus the legend).
pub const MAX_SCALE: u32 = 32;

const WALL: Rgb<u8> = Rgb([32, 32, 40]);
const DOOR: Rgb<u8> = Rgb([240, 140, 20]);
const GLASS: Rgb<u8> = Rgb([130, 200, 235]);
const TALL_FURNITURE: Rgb<u8> = Rgb([110, 72, 40]);
const LOW_FURNITURE: Rgb<u8> = Rgb([205, 170, 115]);
const NO_AREA_LIGHT: Rgb<u8> = Rgb([246, 246, 246]);
const NO_AREA_DARK: Rgb<u8> = Rgb([200, 200, 200]);
const RUBBLE: [Rgb<u8>; 3] = [
    Rgb([190, 190, 190]),
    Rgb([140, 140, 140]),
    Rgb([88, 88, 88]),
];
const THREAT: Rgb<u8> = Rgb([200, 0, 200]);
const THREAT_FILL: Rgb<u8> = Rgb([120, 0, 140]);
const SIGNAL: Rgb<u8> = Rgb([0, 140, 140]);
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const BLACK: Rgb<u8> = Rgb([0, 0, 0]);
const TEXT: Rgb<u8> = Rgb([30, 30, 30]);
const LEGEND_BACKGROUND: Rgb<u8> = Rgb([255, 255, 255]);

/// Victim and evacuation-zone colour of a victim type.
pub fn type_colour(t: VictimType) -> Rgb<u8> {
    match t {
        VictimType::A => Rgb([0, 150, 60]),
        VictimType::B => Rgb([25, 95, 235]),
        VictimType::C => Rgb([225, 25, 25]),
    }
}

/// `usar maps render`: draws `mission` on `region` and writes a PNG to `out`.
/// Returns the picture's size in pixels.
pub fn run(
    catalog: &Catalog,
    mission: &str,
    region: &str,
    scale: u32,
    out: &Path,
) -> Result<(u32, u32)> {
    if !(1..=MAX_SCALE).contains(&scale) {
        bail!("--scale must be 1..={MAX_SCALE} pixels per cell, got {scale}");
    }
    let scenario = catalog.scenario(mission, region)?;
    let img = picture(&scenario, scale);
    let write = || -> Result<()> {
        let mut file = std::io::BufWriter::new(std::fs::File::create(out)?);
        img.write_with_encoder(PngEncoder::new_with_quality(
            &mut file,
            CompressionType::Best,
            FilterType::Adaptive,
        ))?;
        file.flush()?;
        Ok(())
    };
    write().with_context(|| format!("cannot write {}", out.display()))?;
    Ok(img.dimensions())
}

/// Draws a scenario: the map (`scale` pixels per cell) above a legend strip.
pub fn picture(s: &Scenario, scale: u32) -> RgbImage {
    let b = &s.building;
    let m = &s.mission;
    let map_w = b.width as u32 * scale;
    let map_h = b.height as u32 * scale;
    let mut title = format!(
        "{} / {}: {} victims, max score {}",
        m.name,
        s.region.id,
        m.victims.len(),
        m.max_score()
    );
    for p in &m.perturbations {
        title += &match p {
            MissionEvent::Rubble { at_s, .. } => format!(", rubble falls at {at_s} s"),
            MissionEvent::Blackout { from_s, to_s } => format!(", blackout {from_s}-{to_s} s"),
        };
    }
    let legend = Legend::layout(&title, map_w);
    let mut img = RgbImage::from_pixel(map_w, map_h + legend.height, LEGEND_BACKGROUND);
    let mut canvas = Canvas { img: &mut img };
    draw_map(&mut canvas, b, m, scale);
    legend.draw(&mut canvas, map_h);
    img
}

/// The light colour of an area: a fixed hue per area index (golden-ratio
/// steps), stronger for rooms than for hallways.
pub fn area_tint(index: AreaIdx, kind: AreaKind) -> Rgb<u8> {
    let hue = (f64::from(index) * 0.618_033_988_75).fract();
    let (sat, light) = match kind {
        AreaKind::Room | AreaKind::Bathroom => (0.55, 0.84),
        AreaKind::Hallway => (0.25, 0.92),
        AreaKind::Treatment => (0.0, 0.94),
    };
    hsl(hue, sat, light)
}

fn hsl(h: f64, s: f64, l: f64) -> Rgb<u8> {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h * 6.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    Rgb([byte(r), byte(g), byte(b)])
}

fn mix(a: Rgb<u8>, b: Rgb<u8>, alpha: f32) -> Rgb<u8> {
    let ch =
        |i: usize| (f32::from(a.0[i]) * (1.0 - alpha) + f32::from(b.0[i]) * alpha).round() as u8;
    Rgb([ch(0), ch(1), ch(2)])
}

fn darker(c: Rgb<u8>) -> Rgb<u8> {
    mix(c, BLACK, 0.35)
}

/// Pixel drawing with clipping.
struct Canvas<'a> {
    img: &'a mut RgbImage,
}

impl Canvas<'_> {
    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    fn get(&self, x: i64, y: i64) -> Rgb<u8> {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            *self.img.get_pixel(x as u32, y as u32)
        } else {
            WHITE
        }
    }

    fn fill(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb<u8>) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx, yy, c);
            }
        }
    }

    fn blend(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb<u8>, alpha: f32) {
        for yy in y..y + h {
            for xx in x..x + w {
                let old = self.get(xx, yy);
                self.put(xx, yy, mix(old, c, alpha));
            }
        }
    }

    /// Outline of the pixel box `[x, x + w) x [y, y + h)`, `t` pixels thick, inside the box.
    fn outline(&mut self, x: i64, y: i64, w: i64, h: i64, t: i64, c: Rgb<u8>) {
        let t = t.min(w / 2).min(h / 2).max(1);
        self.fill(x, y, w, t, c);
        self.fill(x, y + h - t, w, t, c);
        self.fill(x, y, t, h, c);
        self.fill(x + w - t, y, t, h, c);
    }

    /// A dashed one-pixel line (Bresenham).
    fn dashed_line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: Rgb<u8>) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err, mut n) = (x0, y0, dx + dy, 0u32);
        loop {
            if n % 4 < 2 {
                self.put(x, y, c);
            }
            n += 1;
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    fn text(&mut self, x: i64, y: i64, text: &str, fs: i64, c: Rgb<u8>) {
        for (i, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            let gx = x + i as i64 * 4 * fs;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        self.fill(gx + col * fs, y + row as i64 * fs, fs, fs, c);
                    }
                }
            }
        }
    }
}

/// Width in pixels of `text` at font scale `fs` (3x5 glyphs, one column apart).
fn text_width(text: &str, fs: i64) -> i64 {
    let n = text.chars().count() as i64;
    if n == 0 { 0 } else { n * 4 * fs - fs }
}

/// A square marker of side `s` at `(x, y)`: what the map draws on one cell.
#[derive(Clone, Copy, Debug)]
enum Swatch {
    Cell(Cell),
    NoArea,
    Rubble(u8),
    LaterRubble,
    Victim(VictimType),
    Zone(VictimType),
    ThreatPlate,
    CollapseFill,
    SignalPlate,
}

fn draw_swatch(cv: &mut Canvas<'_>, x: i64, y: i64, s: i64, swatch: Swatch, floor: Rgb<u8>) {
    let m = (s / 8).max(1);
    match swatch {
        Swatch::Cell(cell) => match cell {
            Cell::Floor => cv.fill(x, y, s, s, floor),
            Cell::Door => cv.fill(x, y, s, s, DOOR),
            Cell::Wall => cv.fill(x, y, s, s, WALL),
            Cell::Glass => cv.fill(x, y, s, s, GLASS),
            Cell::TallFurniture => cv.fill(x, y, s, s, TALL_FURNITURE),
            Cell::LowFurniture => {
                cv.fill(x, y, s, s, floor);
                cv.fill(x + m, y + m, s - 2 * m, s - 2 * m, LOW_FURNITURE);
            }
        },
        Swatch::NoArea => {
            for yy in y..y + s {
                for xx in x..x + s {
                    let c = if (xx + yy) % 4 == 0 {
                        NO_AREA_DARK
                    } else {
                        NO_AREA_LIGHT
                    };
                    cv.put(xx, yy, c);
                }
            }
        }
        Swatch::Rubble(h) => {
            let c = RUBBLE[(h.clamp(1, 3) - 1) as usize];
            cv.fill(x + m, y + m, s - 2 * m, s - 2 * m, darker(c));
            cv.fill(x + 2 * m, y + 2 * m, s - 4 * m, s - 4 * m, c);
        }
        Swatch::LaterRubble => {
            // A dashed square: rubble that a perturbation drops during the mission.
            let (x0, y0, x1, y1) = (x + m, y + m, x + s - 1 - m, y + s - 1 - m);
            let t = (s / 8).max(1);
            for i in 0..=(x1 - x0) {
                if (i / t) % 2 == 0 {
                    for k in 0..t {
                        cv.put(x0 + i, y0 + k, RUBBLE[2]);
                        cv.put(x0 + i, y1 - k, RUBBLE[2]);
                        cv.put(x0 + k, y0 + i, RUBBLE[2]);
                        cv.put(x1 - k, y0 + i, RUBBLE[2]);
                    }
                }
            }
        }
        Swatch::Victim(t) => draw_victim(cv, x, y, s, t),
        Swatch::Zone(t) => {
            cv.fill(x, y, s, s, floor);
            cv.blend(x, y, s, s, type_colour(t), 0.45);
            cv.outline(x, y, s, s, (s / 4).max(1), type_colour(t));
        }
        Swatch::ThreatPlate => {
            cv.fill(x + m, y + m, s - 2 * m, s - 2 * m, THREAT);
            for i in 2 * m..s - 2 * m {
                cv.put(x + i, y + i, WHITE);
                cv.put(x + s - 1 - i, y + i, WHITE);
            }
        }
        Swatch::CollapseFill => {
            cv.fill(x, y, s, s, Rgb([255, 235, 255]));
            for yy in y..y + s {
                for xx in x..x + s {
                    if (xx - yy).rem_euclid(4) < 2 {
                        cv.put(xx, yy, THREAT_FILL);
                    }
                }
            }
            cv.outline(x, y, s, s, 1, THREAT_FILL);
        }
        Swatch::SignalPlate => {
            let c = (x as f64 + s as f64 / 2.0, y as f64 + s as f64 / 2.0);
            let r = 0.4 * s as f64;
            for yy in y..y + s {
                for xx in x..x + s {
                    let d = (xx as f64 + 0.5 - c.0).abs() + (yy as f64 + 0.5 - c.1).abs();
                    if d <= r - 1.0 {
                        cv.put(xx, yy, SIGNAL);
                    } else if d <= r {
                        cv.put(xx, yy, WHITE);
                    }
                }
            }
        }
    }
}

/// A disc in the type's colour; critical (C) victims fill the whole cell and
/// get a black ring and a white cross.
fn draw_victim(cv: &mut Canvas<'_>, x: i64, y: i64, s: i64, t: VictimType) {
    let colour = type_colour(t);
    let (cx, cy) = (x as f64 + s as f64 / 2.0, y as f64 + s as f64 / 2.0);
    let critical = t.is_critical();
    let r = if critical {
        s as f64 / 2.0
    } else {
        0.42 * s as f64
    };
    let ring = if critical {
        (s as f64 / 8.0).max(1.0)
    } else {
        1.0
    };
    let edge = if critical { BLACK } else { darker(colour) };
    for yy in y..y + s {
        for xx in x..x + s {
            let d = ((xx as f64 + 0.5 - cx).powi(2) + (yy as f64 + 0.5 - cy).powi(2)).sqrt();
            if d <= r - ring {
                cv.put(xx, yy, colour);
            } else if d <= r {
                cv.put(xx, yy, edge);
            }
        }
    }
    if critical {
        // A centred white cross; its thickness and length share the cell's parity.
        let mut t = (s / 8).max(1);
        if (s - t) % 2 != 0 {
            t += 1;
        }
        let mut len = s / 2;
        if (s - len) % 2 != 0 {
            len += 1;
        }
        let (off, start) = ((s - t) / 2, (s - len) / 2);
        cv.fill(x + start, y + off, len, t, WHITE);
        cv.fill(x + off, y + start, t, len, WHITE);
    }
}

fn draw_map(cv: &mut Canvas<'_>, b: &Building, m: &Mission, scale: u32) {
    let s = i64::from(scale);
    let origin = |c: CellIdx| {
        let (r, col) = b.row_col(c);
        (col as i64 * s, r as i64 * s)
    };
    let floor = |c: CellIdx| match b.area_of(c) {
        NO_AREA => None,
        a => Some(area_tint(a, b.areas[a as usize].kind)),
    };
    // Cells, each room tinted by its area.
    for i in 0..b.len() as CellIdx {
        let (x, y) = origin(i);
        let cell = b.cell(i);
        match floor(i) {
            Some(tint) => draw_swatch(cv, x, y, s, Swatch::Cell(cell), tint),
            None if cell.walkable() => {
                draw_swatch(cv, x, y, s, Swatch::NoArea, WHITE);
                if cell == Cell::Door {
                    draw_swatch(cv, x, y, s, Swatch::Cell(cell), WHITE);
                }
            }
            None => draw_swatch(cv, x, y, s, Swatch::Cell(cell), NO_AREA_LIGHT),
        }
    }
    // Evacuation zones: their walkable cells tinted, their rectangles outlined.
    for i in 0..b.len() as CellIdx {
        if let Some(z) = b.zone_of(i) {
            let (x, y) = origin(i);
            cv.blend(x, y, s, s, type_colour(b.zones[z].victim_type), 0.45);
        }
    }
    for z in &b.zones {
        let (c0, r0) = (
            i64::from(z.rect.x0 - b.origin_x),
            i64::from(z.rect.z0 - b.origin_z),
        );
        let (c1, r1) = (
            i64::from(z.rect.x1 - b.origin_x),
            i64::from(z.rect.z1 - b.origin_z),
        );
        let (c0, r0) = (c0.max(0), r0.max(0));
        let (c1, r1) = (c1.min(b.width as i64 - 1), r1.min(b.height as i64 - 1));
        if c0 <= c1 && r0 <= r1 {
            cv.outline(
                c0 * s,
                r0 * s,
                (c1 - c0 + 1) * s,
                (r1 - r0 + 1) * s,
                (s / 4).max(1),
                type_colour(z.victim_type),
            );
        }
    }
    // Rubble, shaded by height.
    for (i, &h) in m.rubble.iter().enumerate() {
        if h > 0 {
            let (x, y) = origin(i as CellIdx);
            draw_swatch(cv, x, y, s, Swatch::Rubble(h), WHITE);
        }
    }
    // Rubble that perturbations drop later.
    for p in &m.perturbations {
        if let MissionEvent::Rubble { cells, .. } = p {
            for &(c, _) in cells {
                let (x, y) = origin(c);
                draw_swatch(cv, x, y, s, Swatch::LaterRubble, WHITE);
            }
        }
    }
    // Room labels, placed clear of victims, plates and rubble where possible.
    if s >= 4 {
        draw_labels(cv, b, m, s);
    }
    // Threat plates: the cells they fill, a dashed link, the plate itself.
    let centre = |c: CellIdx| {
        let (x, y) = origin(c);
        (x + s / 2, y + s / 2)
    };
    for t in &m.threat_plates {
        for &f in &t.fill {
            let (x, y) = origin(f);
            draw_swatch(cv, x, y, s, Swatch::CollapseFill, WHITE);
        }
        if let Some(&f) = t.fill.first() {
            cv.dashed_line(centre(t.cell), centre(f), THREAT);
        }
    }
    for t in &m.threat_plates {
        let (x, y) = origin(t.cell);
        draw_swatch(cv, x, y, s, Swatch::ThreatPlate, WHITE);
    }
    for p in &m.signal_plates {
        let (x, y) = origin(p.cell);
        draw_swatch(cv, x, y, s, Swatch::SignalPlate, WHITE);
    }
    for v in &m.victims {
        let (x, y) = origin(v.cell);
        draw_swatch(cv, x, y, s, Swatch::Victim(v.victim_type), WHITE);
    }
}

/// Writes each room's id (rooms and bathrooms only) near the middle of the room.
fn draw_labels(cv: &mut Canvas<'_>, b: &Building, m: &Mission, s: i64) {
    let fs = (s / 4).clamp(1, 3);
    let mut busy = vec![false; b.len()];
    for (i, &h) in m.rubble.iter().enumerate() {
        busy[i] |= h > 0;
    }
    for v in &m.victims {
        busy[v.cell as usize] = true;
    }
    for t in &m.threat_plates {
        busy[t.cell as usize] = true;
        for &f in &t.fill {
            busy[f as usize] = true;
        }
    }
    for p in &m.signal_plates {
        busy[p.cell as usize] = true;
    }
    for p in &m.perturbations {
        if let MissionEvent::Rubble { cells, .. } = p {
            for &(c, _) in cells {
                busy[c as usize] = true;
            }
        }
    }
    let mut cells_of: Vec<Vec<CellIdx>> = vec![Vec::new(); b.areas.len()];
    for i in 0..b.len() as CellIdx {
        let a = b.area_of(i);
        if a != NO_AREA {
            cells_of[a as usize].push(i);
        }
    }
    for (a, area) in b.areas.iter().enumerate() {
        if !matches!(area.kind, AreaKind::Room | AreaKind::Bathroom) || cells_of[a].is_empty() {
            continue;
        }
        let label = &area.id;
        let (tw, th) = (text_width(label, fs), 5 * fs);
        let cells = &cells_of[a];
        let (mut r0, mut r1, mut c0, mut c1) = (usize::MAX, 0, usize::MAX, 0);
        for &c in cells {
            let (r, col) = b.row_col(c);
            (r0, r1, c0, c1) = (r0.min(r), r1.max(r), c0.min(col), c1.max(col));
        }
        // Twice the bounding-box centre, in cells, to keep it integral.
        let (cr2, cc2) = ((r0 + r1) as i64, (c0 + c1) as i64);
        let mut order: Vec<CellIdx> = cells.clone();
        order.sort_by_key(|&c| {
            let (r, col) = b.row_col(c);
            let (dr, dc) = (2 * r as i64 - cr2, 2 * col as i64 - cc2);
            (dr * dr + dc * dc, c)
        });
        // Four placements per cell: centred on it, or on its right and/or bottom
        // edge (a label taller or wider than a cell then covers two cells, not three).
        let places = |c: CellIdx| {
            let (r, col) = b.row_col(c);
            let (cx, cy) = (col as i64 * s + s / 2, r as i64 * s + s / 2);
            [(0, 0), (s / 2, 0), (0, s / 2), (s / 2, s / 2)]
                .map(|(dx, dy)| (cx + dx - tw / 2, cy + dy - th / 2))
        };
        let fits = |&(x, y): &(i64, i64)| {
            let (cx0, cy0) = (x.div_euclid(s), y.div_euclid(s));
            let (cx1, cy1) = ((x + tw - 1).div_euclid(s), (y + th - 1).div_euclid(s));
            (cy0..=cy1).all(|r| {
                (cx0..=cx1).all(|col| {
                    r >= 0 && col >= 0 && (r as usize) < b.height && (col as usize) < b.width && {
                        let i = b.idx(r as usize, col as usize);
                        b.area_of(i) as usize == a && !busy[i as usize]
                    }
                })
            })
        };
        let found = order
            .iter()
            .find_map(|&c| places(c).into_iter().find(|p| fits(p)));
        let (x, y) = match found {
            Some(p) => p,
            None => {
                // Crowded room: write on a light patch so the id stays readable.
                let (x, y) = places(order[0])[0];
                cv.blend(x - fs, y - fs, tw + 2 * fs, th + 2 * fs, WHITE, 0.75);
                (x, y)
            }
        };
        cv.text(x, y, label, fs, TEXT);
    }
}

/// The legend strip: a title, then colour swatches with their names.
struct Legend {
    /// Font scale (pixels per font pixel).
    fs: i64,
    /// (x, y relative to the strip, swatch, text)
    items: Vec<(i64, i64, Option<Swatch>, String)>,
    height: u32,
}

const LEGEND_ITEMS: [(Swatch, &str); 19] = [
    (Swatch::Cell(Cell::Wall), "wall"),
    (Swatch::Cell(Cell::Door), "door"),
    (Swatch::Cell(Cell::Glass), "glass"),
    (Swatch::Cell(Cell::TallFurniture), "tall furniture"),
    (Swatch::Cell(Cell::LowFurniture), "low furniture"),
    (Swatch::NoArea, "no area"),
    (Swatch::Rubble(1), "rubble 1"),
    (Swatch::Rubble(2), "rubble 2"),
    (Swatch::Rubble(3), "rubble 3"),
    (Swatch::LaterRubble, "rubble later"),
    (Swatch::Victim(VictimType::A), "victim A"),
    (Swatch::Victim(VictimType::B), "victim B"),
    (Swatch::Victim(VictimType::C), "victim C critical"),
    (Swatch::Zone(VictimType::A), "zone A"),
    (Swatch::Zone(VictimType::B), "zone B"),
    (Swatch::Zone(VictimType::C), "zone C"),
    (Swatch::ThreatPlate, "threat plate"),
    (Swatch::CollapseFill, "collapse fill"),
    (Swatch::SignalPlate, "signal plate"),
];

/// Left-to-right placement of legend items, wrapping at the strip's width.
struct Flow {
    x: i64,
    y: i64,
    pad: i64,
    width: i64,
    row_h: i64,
}

impl Flow {
    /// Places an item `w` pixels wide followed by `sep` pixels of space.
    fn place(&mut self, w: i64, sep: i64) -> (i64, i64) {
        if self.x > self.pad && self.x + w > self.width - self.pad {
            self.newline();
        }
        let at = (self.x, self.y);
        self.x += w + sep;
        at
    }

    fn newline(&mut self) {
        self.x = self.pad;
        self.y += self.row_h;
    }
}

impl Legend {
    /// Swatch side at font scale `fs`; rows are `11 * fs` apart.
    const fn swatch(fs: i64) -> i64 {
        8 * fs
    }

    /// Lays the legend out for a strip `width` pixels wide (the map's width):
    /// the title's words on the first rows, then the swatches, wrapping as needed.
    fn layout(title: &str, width: u32) -> Legend {
        let width = i64::from(width);
        let fs: i64 = if width >= 560 { 2 } else { 1 };
        let pad = 4 * fs;
        let sw = Self::swatch(fs);
        let mut flow = Flow {
            x: pad,
            y: pad,
            pad,
            width,
            row_h: 11 * fs,
        };
        let mut items = Vec::new();
        for word in title.split_whitespace() {
            let word = word.to_uppercase();
            let (x, y) = flow.place(text_width(&word, fs), 4 * fs);
            items.push((x, y, None, word));
        }
        flow.newline();
        for (swatch, name) in LEGEND_ITEMS {
            let name = name.to_uppercase();
            let (x, y) = flow.place(sw + 3 * fs + text_width(&name, fs), 9 * fs);
            items.push((x, y, Some(swatch), name));
        }
        let bottom = items.iter().map(|it| it.1 + sw).max().unwrap_or(0);
        Legend {
            fs,
            items,
            height: (bottom + pad) as u32,
        }
    }

    fn draw(&self, cv: &mut Canvas<'_>, top: u32) {
        let top = i64::from(top);
        let fs = self.fs;
        let sw = Self::swatch(fs);
        let text_dy = 3 * fs / 2;
        // A rule between the map and the legend.
        cv.fill(0, top, i64::from(cv.img.width()), (fs / 2).max(1), WALL);
        for (x, y, swatch, text) in &self.items {
            let y = top + y;
            match swatch {
                Some(swatch) => {
                    draw_swatch(cv, *x, y, sw, *swatch, Rgb([235, 235, 235]));
                    cv.text(x + sw + 3 * fs, y + text_dy, text, fs, TEXT);
                }
                None => cv.text(*x, y + text_dy, text, fs, TEXT),
            }
        }
    }
}

/// 3x5 glyphs, one row per byte (bit 2 = left column). Lower case is drawn as
/// upper case; unknown characters are blank.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'F' => [0b111, 0b100, 0b110, 0b100, 0b100],
        'G' => [0b011, 0b100, 0b101, 0b101, 0b011],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'K' => [0b101, 0b101, 0b110, 0b101, 0b101],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'Q' => [0b010, 0b101, 0b101, 0b110, 0b011],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'V' => [0b101, 0b101, 0b101, 0b101, 0b010],
        'W' => [0b101, 0b101, 0b111, 0b111, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        'Z' => [0b111, 0b001, 0b010, 0b100, 0b111],
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b110, 0b001, 0b010, 0b100, 0b111],
        '3' => [0b110, 0b001, 0b010, 0b001, 0b110],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b110, 0b001, 0b110],
        '6' => [0b011, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b110],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        ':' => [0b000, 0b010, 0b000, 0b010, 0b000],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        ',' => [0b000, 0b000, 0b000, 0b010, 0b100],
        '(' => [0b010, 0b100, 0b100, 0b100, 0b010],
        ')' => [0b010, 0b001, 0b001, 0b001, 0b010],
        _ => [0; 5],
    }
}
