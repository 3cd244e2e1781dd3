"""When the log tests may use the usar CLI (conftest.usar_bin): a stale or
missing binary skips them locally and fails them under CI."""

import os
from pathlib import Path

import pytest

from conftest import build_inputs, stale_input, under_ci, usar_bin_problem


def fake_build(tmp_path: Path, sources: dict[str, float], built: float) -> Path:
    """A `usar` binary built at `built` with a dep-info file naming `sources` (name -> mtime)."""
    deps = []
    for name, mtime in sources.items():
        f = tmp_path / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("// source")
        os.utime(f, (mtime, mtime))
        deps.append(str(f).replace(" ", "\\ "))
    binary = tmp_path / "target" / "debug" / "usar"
    binary.parent.mkdir(parents=True)
    binary.write_text("")
    (binary.parent / "usar.d").write_text(f"{binary}: {' '.join(deps)}\n")
    os.utime(binary, (built, built))
    return binary


def test_dep_info_names_the_inputs(tmp_path):
    binary = fake_build(tmp_path, {"src/main.rs": 100, "maps/a b.json": 100}, built=200)
    assert build_inputs(binary) == [tmp_path / "src/main.rs", tmp_path / "maps/a b.json"]
    assert stale_input(binary) is None
    assert usar_bin_problem(binary, explicit=True, ci=True) is None


def test_a_newer_or_removed_input_makes_it_stale(tmp_path):
    binary = fake_build(tmp_path, {"src/main.rs": 100, "crate/src/lib.rs": 300}, built=200)
    assert stale_input(binary) == tmp_path / "crate/src/lib.rs"
    assert "older than" in usar_bin_problem(binary, explicit=False, ci=False)
    # USAR_BIN is trusted as it is, except under CI.
    assert usar_bin_problem(binary, explicit=True, ci=False) is None
    assert "older than" in usar_bin_problem(binary, explicit=True, ci=True)
    fresh = fake_build(tmp_path / "b", {"src/main.rs": 100}, built=200)
    (tmp_path / "b" / "src/main.rs").unlink()
    assert stale_input(fresh) == tmp_path / "b" / "src/main.rs"


def test_missing_binary(tmp_path):
    assert "not built" in usar_bin_problem(None, explicit=False, ci=True)
    assert "not a file" in usar_bin_problem(tmp_path / "nothing", explicit=True, ci=True)


@pytest.mark.parametrize(
    ("value", "ci"), [(None, False), ("", False), ("0", False), ("false", False), ("true", True), ("1", True)]
)
def test_under_ci(monkeypatch, value, ci):
    if value is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", value)
    assert under_ci() is ci
