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
//! - [`serve`]: `usar serve`.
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
