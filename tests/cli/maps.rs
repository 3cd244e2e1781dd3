//! End-to-end tests of `usar maps …`: they run the built binary.
//!
//! The source-data checks read `../shared/maps-source` (relative to the
//! repository root); when that folder is absent they print a note and skip
//! only that part, except when the `CI` environment variable is set: then
//! they fail, naming the folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MISSIONS: [&str; 5] = ["saturn-a", "saturn-b", "saturn-c", "saturn-d", "training"];

/// The ASIST overlay file each mission is converted from.
const OVERLAYS: [(&str, &str); 5] = [
    ("saturn-a", "MapBlocks_SaturnA_2.3_xyz.csv"),
    ("saturn-b", "MapBlocks_SaturnB_2.3_xyz.csv"),
    ("saturn-c", "MapBlocks_SaturnC_2.3_xyz.csv"),
    ("saturn-d", "MapBlocks_SaturnD_2.3_xyz.csv"),
    ("training", "MapBlocks_Training_Saturn_2.4_xyz.csv"),
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Whether the tests run under CI: the `CI` environment variable is set (and
/// is not empty, `0` or `false`).
fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

/// The ASIST source folder. When it is absent, the checks that need it are
/// skipped with a printed note, except under CI, where they fail: CI must
/// check the committed maps against their source.
fn source_dir() -> Option<PathBuf> {
    source_dir_at(root().join("../shared/maps-source"), under_ci())
}

fn source_dir_at(dir: PathBuf, ci: bool) -> Option<PathBuf> {
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(
        !ci,
        "{} is missing, and CI is set: under CI the maps must be checked against the ASIST \
         Study 3 source files. Put that data (see maps/README.md) in ../shared/maps-source \
         beside the repository, or unset CI to skip these checks locally.",
        dir.display()
    );
    println!(
        "note: {} is absent; skipping the checks against the ASIST source files \
         (with the CI variable set this fails instead)",
        dir.display()
    );
    None
}

#[test]
fn a_missing_source_folder_skips_locally() {
    assert_eq!(source_dir_at(root().join("no-such-folder"), false), None);
}

#[test]
#[should_panic(expected = "is missing, and CI is set")]
fn a_missing_source_folder_fails_under_ci() {
    source_dir_at(root().join("no-such-folder"), true);
}

fn usar(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_usar"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run the usar binary")
}

fn ok(args: &[&str]) -> String {
    let out = usar(args);
    assert!(
        out.status.success(),
        "usar {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 stdout")
}

fn stats() -> BTreeMap<String, serde_json::Value> {
    let text = ok(&["maps", "stats", "--json"]);
    let list: Vec<serde_json::Value> = serde_json::from_str(&text).expect("stats --json is JSON");
    list.into_iter()
        .map(|s| (s["mission"].as_str().expect("mission id").to_string(), s))
        .collect()
}

#[test]
fn stats_json_keys_come_in_documented_order() {
    let text = ok(&["maps", "stats", "--json"]);
    assert!(
        text.starts_with(
            r#"[{"mission":"saturn-a","width":139,"height":76,"rooms":64,"victims":{"A":10,"B":10,"C":15},"rubble_blocks":951,"threat_plates":8,"signal_plates":67,"evacuation_zones":6},"#
        ),
        "{text}"
    );
    let ids: Vec<String> = stats().into_keys().collect();
    let mut expected: Vec<String> = MISSIONS.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(ids, expected);
}

#[test]
fn stats_match_the_asist_counts() {
    let s = stats();
    // (mission, rubble blocks, threat plates): ASIST Study 3 overlay counts.
    for (id, rubble, threats) in [
        ("saturn-a", 951, 8),
        ("saturn-b", 843, 10),
        ("saturn-c", 951, 8),
        ("saturn-d", 943, 9),
    ] {
        let m = &s[id];
        assert_eq!(m["width"], 139, "{id}");
        assert_eq!(m["height"], 76, "{id}");
        assert_eq!(m["rooms"], 64, "{id}");
        assert_eq!(
            m["victims"],
            serde_json::json!({"A": 10, "B": 10, "C": 15}),
            "{id}"
        );
        assert_eq!(m["rubble_blocks"], rubble, "{id}");
        assert_eq!(m["threat_plates"], threats, "{id}");
        assert_eq!(m["signal_plates"], 67, "{id}");
        assert_eq!(m["evacuation_zones"], 6, "{id}");
    }
}

/// What a mission should hold, counted straight from its overlay CSV.
#[derive(Debug, Default, PartialEq)]
struct Recount {
    victims: [u64; 3],
    /// Gravel blocks per column, each column capped at 3 (the converter's rule).
    rubble_blocks: u64,
    threat_plates: u64,
    signal_plates: u64,
    /// Blocks outside the building grid (skipped by the converter).
    outside: u64,
}

struct Grid {
    origin_x: i64,
    origin_z: i64,
    width: i64,
    height: i64,
}

impl Grid {
    fn committed() -> Grid {
        let text = std::fs::read_to_string(root().join("maps/saturn/building.json"))
            .expect("read maps/saturn/building.json");
        let b: serde_json::Value = serde_json::from_str(&text).expect("building JSON");
        let n = |k: &str| b[k].as_i64().expect(k);
        Grid {
            origin_x: n("origin_x"),
            origin_z: n("origin_z"),
            width: n("width"),
            height: n("height"),
        }
    }

    fn contains(&self, x: i64, z: i64) -> bool {
        (0..self.width).contains(&(x - self.origin_x))
            && (0..self.height).contains(&(z - self.origin_z))
    }
}

fn recount(path: &Path, grid: &Grid) -> Recount {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .expect("open overlay CSV");
    let mut r = Recount::default();
    let mut gravel: BTreeMap<(i64, i64), u64> = BTreeMap::new();
    for rec in rdr.records() {
        let rec = rec.expect("CSV row");
        let xyz: Vec<i64> = rec[0]
            .split_whitespace()
            .map(|v| v.parse().expect("LocationXYZ number"))
            .collect();
        let (x, z) = (xyz[0], xyz[2]);
        if !grid.contains(x, z) {
            r.outside += 1;
            continue;
        }
        match &rec[1] {
            "block_victim_1" => r.victims[0] += 1,
            "block_victim_1b" => r.victims[1] += 1,
            "block_victim_proximity" => r.victims[2] += 1,
            "gravel" => *gravel.entry((x, z)).or_default() += 1,
            "block_rubble_collapse" => r.threat_plates += 1,
            "block_signal_victim" => r.signal_plates += 1,
            other => panic!("{}: unexpected block type {other}", path.display()),
        }
    }
    r.rubble_blocks = gravel.values().map(|&n| n.min(3)).sum();
    r
}

#[test]
fn stats_match_a_recount_of_the_source_csv_files() {
    let Some(source) = source_dir() else { return };
    let grid = Grid::committed();
    let s = stats();
    for (id, file) in OVERLAYS {
        let want = recount(&source.join(file), &grid);
        let m = &s[id];
        let got = Recount {
            victims: [
                m["victims"]["A"].as_u64().unwrap(),
                m["victims"]["B"].as_u64().unwrap(),
                m["victims"]["C"].as_u64().unwrap(),
            ],
            rubble_blocks: m["rubble_blocks"].as_u64().unwrap(),
            threat_plates: m["threat_plates"].as_u64().unwrap(),
            signal_plates: m["signal_plates"].as_u64().unwrap(),
            outside: want.outside,
        };
        assert_eq!(got, want, "{id} ({file})");
        // Only the training overlay reaches outside the building grid.
        assert_eq!(want.outside, if id == "training" { 20 } else { 0 }, "{id}");
    }
}

/// Every file under `dir`, as paths relative to it.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir") {
            let p = e.expect("dir entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).expect("under dir").to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn import_reproduces_the_committed_maps_byte_for_byte() {
    let Some(source) = source_dir() else { return };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("maps");
    let report = ok(&[
        "maps",
        "import",
        "--source",
        source.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        report.contains("training: 20 blocks outside the building grid skipped"),
        "{report}"
    );
    let produced = files(&out);
    // Everything in maps/ except the hand-written files comes from the importer.
    let committed: Vec<PathBuf> = files(&root().join("maps"))
        .into_iter()
        .filter(|p| p != Path::new("README.md") && p != Path::new("regions.json"))
        .collect();
    assert_eq!(produced, committed);
    for rel in &produced {
        let new = std::fs::read(out.join(rel)).expect("read produced file");
        let old = std::fs::read(root().join("maps").join(rel)).expect("read committed file");
        assert!(
            new == old,
            "maps/{} differs from a fresh import; run `cargo run -- maps import --out maps`",
            rel.display()
        );
    }
}

#[test]
fn render_writes_a_png_of_the_expected_size() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let png = tmp.path().join("tmp.png");
    let stdout = ok(&["maps", "render", "saturn-a", "--out", png.to_str().unwrap()]);
    assert!(stdout.contains("1112x684"), "{stdout}");
    let bytes = std::fs::read(&png).expect("PNG written");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let img = image::load_from_memory(&bytes).expect("decodes").to_rgb8();
    // 139 x 76 cells at the default 8 px, plus the 76 px legend strip below.
    assert_eq!(img.dimensions(), (139 * 8, 76 * 8 + 76));
    // Victim v01 (type A) is at x=-2205, z=0: column 20, row 11. Its cell's
    // centre pixel has the type-A colour.
    assert_eq!(img.get_pixel(20 * 8 + 4, 11 * 8 + 4).0, [0, 150, 60]);
    // The top-left corner cell (x=-2225, z=-11) is floor in no area: no area hatch.
    assert_eq!(img.get_pixel(1, 1).0, [246, 246, 246]);

    let small = tmp.path().join("top-left.png");
    ok(&[
        "maps",
        "render",
        "saturn-a",
        "--region",
        "top-left",
        "--scale",
        "4",
        "--out",
        small.to_str().unwrap(),
    ]);
    let img = image::open(&small).expect("decodes").to_rgb8();
    assert_eq!(img.width(), 28 * 4);
    assert!(img.height() > 17 * 4, "legend below the map");
}

#[test]
fn render_rejects_unknown_mission_region_and_scale() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let png = tmp.path().join("x.png");
    let png = png.to_str().unwrap();

    let out = usar(&["maps", "render", "saturn-z", "--out", png]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown mission `saturn-z`"), "{err}");
    for id in MISSIONS {
        assert!(err.contains(id), "stderr should list {id}: {err}");
    }
    assert!(!Path::new(png).exists());

    let out = usar(&[
        "maps", "render", "saturn-a", "--region", "attic", "--out", png,
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown region `attic`"), "{err}");
    assert!(err.contains("top-left"), "{err}");

    let out = usar(&["maps", "render", "saturn-a", "--scale", "0", "--out", png]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--scale"));
}
