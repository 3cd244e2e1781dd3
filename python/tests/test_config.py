"""Configs go through the Rust configs: defaults come from Rust, bad fields raise naming the field."""

import pytest

import usar


def test_defaults_are_the_rust_defaults():
    c = usar.grid_config()
    assert c["mission"] == "saturn-a" and c["region"] == "full"
    assert list(c["roles"]) == ["medic", "engineer", "transporter"]
    assert c["features"]["markers"] is True
    assert usar.GridEnv().config == c
    g = usar.graph_config()
    assert g["region"] == "left" and list(g["roles"]) == ["engineer", "medic", "transporter"]
    assert "rewards" in g and "build" in g and g["agent_rewards"] == "own"
    assert usar.GraphEnv().config == g


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: usar.GridEnv(planing=False), "planing"),
        (lambda: usar.GridEnv(features={"markers": 3}), "features.markers"),
        (lambda: usar.GridEnv(fov={"range": 0}), "fov.range"),
        (lambda: usar.GridEnv(critical_radius=0), "critical_radius"),
        (lambda: usar.GridEnv(randomization="everything"), "randomization"),
        (lambda: usar.GridEnv(roles=["engineer", "engineer", "transporter"]), "roles"),
        (lambda: usar.GridEnv(mission="saturn-z"), "mission"),
        (lambda: usar.GridEnv(region="nowhere"), "region"),
        (lambda: usar.GraphEnv(max_steps=0), "max_steps"),
        (lambda: usar.GraphEnv(rewards={"rubble_cleard": 1.0}), "rewards.rubble_cleard"),
        (lambda: usar.GraphEnv(build={"rubble": "lots"}), "build.rubble"),
        (lambda: usar.GraphEnv(randomize=3), "randomize"),
        (lambda: usar.GraphEnv(agent_rewards="mine"), "agent_rewards"),
        (lambda: usar.GraphEnv(roles=[]), "roles"),
        (lambda: usar.GraphEnv(region=5), "region"),
        (lambda: usar.VecGraphEnv(n_envs=0), "n_envs"),
        (lambda: usar.VecGraphEnv(max_step=3), "max_step"),
    ],
)
def test_bad_configs_name_the_field(make, field):
    with pytest.raises(usar.ConfigError) as e:
        make()
    assert e.value.field == field
    assert field.split(".")[-1] in str(e.value)
    assert isinstance(e.value, ValueError)


def test_non_dict_config():
    with pytest.raises(usar.ConfigError):
        usar.GridEnv(config=[1, 2])
    with pytest.raises(usar.ConfigError):
        usar.GridEnv(fov={"range": object()})
