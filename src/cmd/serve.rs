//! `usar serve`: a static file server for the browser client.
//!
//! Serves a directory (the repository root by default, so `index.html` and
//! `static/pkg` are both reachable) on 127.0.0.1. Nothing here is needed by
//! the client: any static file server works.

use anyhow::{Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use tower_http::services::ServeDir;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Port on 127.0.0.1 (0: any free port; the printed URL names it).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Directory to serve (the repository root holds index.html).
    #[arg(long, default_value = ".")]
    pub dir: PathBuf,
}

pub fn run(args: &ServeArgs) -> Result<()> {
    serve(args.port, &args.dir)
}

pub fn serve(port: u16, dir: &Path) -> Result<()> {
    anyhow::ensure!(dir.is_dir(), "{} is not a directory", dir.display());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(("127.0.0.1", port))
            .await
            .with_context(|| format!("binding 127.0.0.1:{port}"))?;
        let addr = listener.local_addr()?;
        let index = if dir.join("index.html").is_file() {
            "index.html?mode=solo&mission=saturn-a&role=medic&seed=1"
        } else {
            ""
        };
        println!("serving {} at http://{addr}/{index}", dir.display());
        let app = axum::Router::new().fallback_service(ServeDir::new(dir));
        axum::serve(listener, app).await.context("serving")?;
        Ok(())
    })
}
