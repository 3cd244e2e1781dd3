//! One module per `usar` command: its arguments (clap) and what it does.
//!
//! - [`advisor`]: `usar advisor data|eval` (and the advisor every native
//!   producer builds);
//! - [`maps`]: `usar maps import|stats|render`, with the converter in
//!   [`import`] and the PNG pictures in [`picture`];
//! - [`graph`]: `usar graph stats|baselines`;
//! - [`bench`]: `usar bench grid|graph|web`;
//! - [`generate`]: `usar generate`;
//! - [`calibrate`]: `usar calibrate`;
//! - [`features`]: `usar features` (also the `.npz` writer of `generate --features`);
//! - [`replay`]: `usar replay LOG`;
//! - [`serve`]: `usar serve`;
//! - [`teammates`]: `usar teammates eval` (the learned teammate's M1).
//!
//! This is the only place that reads and writes files for `usar-core`.

pub mod advisor;
pub mod bench;
pub mod calibrate;
pub mod features;
pub mod generate;
pub mod graph;
pub mod import;
pub mod maps;
pub mod picture;
pub mod replay;
pub mod serve;
pub mod teammates;

/// The value parser of every `--seed`: a number, or `entropy` (the default),
/// which draws the parent seed from the operating system and prints it, so
/// no run starts from a hand-picked seed and every run can be repeated with
/// `--seed N`. The seed also goes into each command's summary and logs.
pub fn seed_arg(s: &str) -> Result<u64, String> {
    if s != "entropy" {
        return s
            .parse()
            .map_err(|_| format!("`{s}` is neither a seed (a whole number) nor `entropy`"));
    }
    let mut b = [0u8; 8];
    getrandom::fill(&mut b).map_err(|e| format!("the system's random source failed: {e}"))?;
    let seed = usar_core::seed::parent_from_entropy(b);
    eprintln!("seed {seed} (drawn from the system's entropy; --seed {seed} repeats this run)");
    Ok(seed)
}
