"""Shared fixtures: the `usar` command line, and small session logs and
feature files it makes (so the readers are tested on what the CLI writes now)."""

from __future__ import annotations

import json
import os
import re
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


def under_ci() -> bool:
    """The tests run under CI: `CI` is set and is not empty, `0` or `false`
    (the rule of the Rust tests, tests/cli/maps.rs)."""
    return os.environ.get("CI", "") not in ("", "0", "false")


def build_inputs(binary: Path) -> list[Path]:
    """The files cargo built `binary` from, read from its dep-info file (`usar.d`
    beside it: every Rust source and every included map), else every Rust
    source under crate/src and src."""
    dep_info = binary.with_name(binary.name + ".d")
    if not dep_info.is_file():
        return [f for d in ("crate/src", "src") for f in (REPO / d).rglob("*.rs")]
    files = []
    for line in dep_info.read_text().splitlines():
        _, sep, deps = line.partition(": ")
        if sep:
            files += [Path(f.replace("\\ ", " ")) for f in re.split(r"(?<!\\) ", deps.strip()) if f]
    return files


def stale_input(binary: Path) -> Path | None:
    """An input of `binary` changed (or removed) since it was built, or None."""
    built = binary.stat().st_mtime
    for f in build_inputs(binary):
        if not f.exists() or f.stat().st_mtime > built:
            return f
    return None


def usar_bin_problem(p: Path | None, explicit: bool, ci: bool) -> str | None:
    """Why the CLI at `p` cannot serve the log tests, or None. A binary named by
    `USAR_BIN` (`explicit`) is taken as it is, except under CI, where it must
    also be newer than its inputs."""
    if p is None:
        return "the usar CLI is not built (cargo build -p usar, or set USAR_BIN)"
    if not p.is_file():
        return f"USAR_BIN={p} is not a file"
    # Logs of a CLI built from older rules would not replay in this build's core.
    if ci or not explicit:
        stale = stale_input(p)
        if stale is not None:
            return f"{p} is older than {stale}: rebuild it (cargo build -p usar)"
    return None


@pytest.fixture(scope="session")
def usar_bin() -> Path:
    """The usar CLI. Skips the tests that need it when it is missing or stale,
    except under CI, where that fails them: CI must run them."""
    p = find_usar_bin()
    problem = usar_bin_problem(p, bool(os.environ.get("USAR_BIN")), under_ci())
    if problem is not None:
        if under_ci():
            pytest.fail(f"{problem} (CI is set: a missing or stale CLI fails)", pytrace=False)
        pytest.skip(problem)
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
