"""Readers of session logs and `usar features` files, on files the CLI wrote."""

import numpy as np
import pytest

import usar


def test_read_log(generated):
    log = usar.read_log(generated["log0"])
    start, stop = log.start(), log.stop()
    assert start["format"] == "usar-session-log/1"
    assert start["config"]["region"] == "top-left"
    assert log.trial_id and len(log) == len(log.messages())
    steps = log.steps()
    t = len(steps["step"])
    assert t == stop["step"] == 240
    assert steps["actions"].shape == (t, 3) and steps["x"].shape == (t, 3)
    assert steps["step"].tolist() == list(range(1, t + 1))
    assert steps["score"][-1] == stop["score"]
    assert all("event" in e or "sub_type" in e or e for e in log.events())
    rep = log.replay()
    assert rep["state_hash"] == stop["state_hash"] and rep["steps"] == t and rep["score"] == stop["score"]


def test_bad_log_names_the_line(generated, tmp_path):
    lines = generated["log0"].read_text().splitlines(keepends=True)
    lines[3] = lines[3].replace('"step":', '"stpe":', 1)
    bad = tmp_path / "bad.jsonl"
    bad.write_text("".join(lines))
    with pytest.raises(usar.LogError, match="line 4"):
        usar.read_log(bad)


def test_replay_detects_a_changed_input(generated, tmp_path):
    text = generated["log0"].read_text()
    changed = text.replace('"action":"forward_1"', '"action":"turn_left"', 1)
    assert changed != text
    p = tmp_path / "changed.jsonl"
    p.write_text(changed)
    with pytest.raises(usar.LogError):
        usar.read_log(p).replay()


def test_features_files_equal_the_logs_features(generated):
    for npz in ("feat_npz", "gen_npz"):
        fs = usar.read_features(generated[npz])
        assert len(fs) == 2 and fs.names == usar.FEATURE_NAMES
        assert fs.manifest["features_version"] == usar.FEATURES_VERSION
        for m, log in enumerate(["log0", "log1"]):
            want = usar.read_log(generated[log]).features()
            got = fs.mission(m)
            np.testing.assert_array_equal(got["features"], want["features"])
            np.testing.assert_array_equal(got["step"], want["step"])
            np.testing.assert_array_equal(got["m1"], want["m1"])
            np.testing.assert_array_equal(got["m1_ahead"], want["m1_ahead"])
            assert got["m1_final"] == want["m1_final"]
    sampled = usar.read_log(generated["log0"]).features(every=40)
    assert sampled["step"].tolist() == list(range(40, 241, 40))


def test_read_features_rejects_other_files(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(ValueError, match="missing"):
        usar.read_features(p)
