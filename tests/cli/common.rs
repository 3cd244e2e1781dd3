//! What the CLI tests that run `usar serve` as a process share.

#![allow(dead_code)] // each test file uses its own part

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// Starts `usar serve` on a free port with `--data data` and `extra`
/// arguments; returns it, its address and what it printed before the
/// address.
pub fn serve(data: &Path, extra: &[&str]) -> (Child, SocketAddr, Vec<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_usar"))
        .args(["serve", "--addr", "127.0.0.1:0", "--data"])
        .arg(data)
        .args(["--dir", env!("CARGO_MANIFEST_DIR")])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let out = BufReader::new(child.stdout.take().unwrap());
    match address(out) {
        Ok((addr, printed)) => (child, addr, printed),
        Err(printed) => {
            let status = child.wait();
            panic!("usar serve exited ({status:?}) after printing {printed:?}");
        }
    }
}

/// Reads the server's output up to its URL; then keeps draining it (so the
/// server never blocks on a full pipe).
fn address(
    mut out: impl BufRead + Send + 'static,
) -> Result<(SocketAddr, Vec<String>), Vec<String>> {
    let mut printed = Vec::new();
    loop {
        let mut line = String::new();
        if out.read_line(&mut line).unwrap_or(0) == 0 {
            return Err(printed);
        }
        if let Some(rest) = line.split("http://").nth(1) {
            let addr = rest.split('/').next().unwrap().parse().unwrap();
            std::thread::spawn(move || for _ in out.lines() {});
            return Ok((addr, printed));
        }
        printed.push(line);
    }
}
