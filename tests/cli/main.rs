//! The `usar` command line's integration tests, one binary (linked once with
//! the server, the tract runtime and the CLI's other dependencies).

mod advisor;
mod common;
mod features_archive;
#[path = "../../server/tests/it/common.rs"]
mod http;
mod maps;
mod replay;
mod serve;
mod study;
mod teammates;
