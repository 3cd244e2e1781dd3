"""Shared fixtures: the `usar` command line, and small session logs and
feature files it makes (so the readers are tested on what the CLI writes now)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# A short top-left mission without markers, so its inputs are plain actions.
GEN_CONFIG = {
    "mission": "saturn-a",
    "region": "top-left",
    "planning": False,
    "mission_steps": 240,
    "randomization": "victims",
    "features": {"markers": False},
}


def find_usar_bin() -> Path | None:
    """`USAR_BIN`, else the debug or release build under the target directory."""
    if os.environ.get("USAR_BIN"):
        return Path(os.environ["USAR_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    if not target.is_absolute():
        target = REPO / target
    for profile in ("debug", "release"):
        p = target / profile / "usar"
        if p.exists():
            return p
    found = shutil.which("usar")
    return Path(found) if found else None


def newest_source() -> float:
    """Modification time of the newest Rust source the CLI's simulation is built from."""
    return max(f.stat().st_mtime for d in ("crate/src", "src") for f in (REPO / d).rglob("*.rs"))


@pytest.fixture(scope="session")
def usar_bin() -> Path:
    p = find_usar_bin()
    if p is None:
        pytest.skip("the usar CLI is not built (cargo build -p usar, or set USAR_BIN)")
    # Logs of a CLI built from older rules would not replay in this build's core.
    if not os.environ.get("USAR_BIN") and p.stat().st_mtime < newest_source():
        pytest.skip(f"{p} is older than the sources: rebuild it (cargo build -p usar)")
    return p


@pytest.fixture(scope="session")
def generated(usar_bin: Path, tmp_path_factory) -> dict[str, Path]:
    """Two logs from `usar generate`, their features as `generate --features`
    writes them, and the same from `usar features`."""
    d = tmp_path_factory.mktemp("gen")
    cfg = d / "config.json"
    cfg.write_text(json.dumps(GEN_CONFIG))
    logs = d / "logs"
    subprocess.run(
        [str(usar_bin), "generate", "--config", str(cfg), "--episodes", "2", "--seed", "11",
         "--out", str(logs), "--features", str(d / "gen.npz")],
        check=True, capture_output=True, text=True,
    )
    subprocess.run(
        [str(usar_bin), "features", str(logs), "--out", str(d / "feat.npz")],
        check=True, capture_output=True, text=True,
    )
    return {
        "logs": logs,
        "log0": logs / "episode-00000.jsonl",
        "log1": logs / "episode-00001.jsonl",
        "gen_npz": d / "gen.npz",
        "feat_npz": d / "feat.npz",
    }
