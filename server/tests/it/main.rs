//! The trial server's integration tests, in-process over loopback; one binary,
//! so the server and its dependencies are linked once.

mod admin;
mod common;
mod serve;
mod study;
