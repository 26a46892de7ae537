import pytest

from world.env import PlatoonEnv
from world.scenario_config import load_scenario_file
from world.typed_config import ConfigError


def write(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,words", [
    ("base:\n  densty: medium\n", ["bad.yaml", "densty", "unknown key"]),
    ("base:\n  n_cavs: three\n", ["bad.yaml", "n_cavs", "three"]),
    ("base:\n  n_cavs: 11\n", ["bad.yaml", "n_cavs", "11", "range"]),
    ("base:\n  density: extreme\n", ["bad.yaml", "density", "extreme"]),
    ("base:\n  density: 500\n", ["bad.yaml", "density", "500"]),
    ("base:\n  d_vision: 5\n", ["bad.yaml", "d_vision", "5"]),
    ("variants:\n  v1:\n    disturbances: {accident: {lanes: [0, 7]}}\n", ["bad.yaml", "accident.lanes", "7"]),
    ("variants:\n  v1:\n    disturbances: {meteor: {}}\n", ["bad.yaml", "meteor"]),
    ("base: [1, 2]\n", ["bad.yaml", "base"]),
    ("nam: x\n", ["bad.yaml", "nam"]),
    ("base:\n  drivers: {aggressive: 0.5, sleepy: 0.5}\n", ["bad.yaml", "drivers.sleepy"]),
    # a scripted brake harder than the shield assumes an HDV can brake
    ("variants:\n  v1:\n    disturbances: {emergency_brake: {decel: 7.5}}\n",
     ["bad.yaml", "emergency_brake.decel", "7.5", "hdv_brake_max", "shield.yaml"]),
])
def test_bad_yaml_names_file_key_value(tmp_path, text, words):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_scenario_file(p)
    msg = str(exc.value)
    for w in words:
        assert w in msg, (w, msg)


def test_unknown_scenario_and_variant():
    with pytest.raises(ConfigError, match="nope"):
        PlatoonEnv(scenario="nope")
    with pytest.raises(ConfigError, match="variant"):
        PlatoonEnv(scenario="traffic_accident", variant="nope")


def test_bad_override_density():
    with pytest.raises(ConfigError, match="density"):
        PlatoonEnv(scenario="traffic_accident", density="impossible")
    with pytest.raises(ConfigError, match="n_cavs"):
        PlatoonEnv(scenario="traffic_accident", n_cavs=0)


def test_shield_file_overrides_the_defaults_and_names_bad_keys(tmp_path):
    from world.shield import DEFAULT_SHIELD, load_shield

    p = write(tmp_path, "contact: circles\n")
    sh = load_shield(p)
    assert sh.contact == "circles" and sh.d_min == DEFAULT_SHIELD.d_min
    for text, words in (("d_mni: 2\n", ["bad.yaml", "d_mni", "unknown key"]),
                        ("hdv_brake_max: 40\n", ["bad.yaml", "hdv_brake_max", "40", "range"]),
                        ("contact: spheres\n", ["bad.yaml", "contact", "spheres"])):
        p = write(tmp_path, text)
        with pytest.raises(ConfigError) as exc:
            load_shield(p)
        assert all(w in str(exc.value) for w in words), str(exc.value)


def test_an_env_from_a_config_record():
    cfg = load_scenario_file("traffic_accident").variant("block_left_two")
    env = PlatoonEnv(config=cfg)
    env.reset(seed=1)
    assert env.cfg == cfg and env.scenario_file.variants == {"block_left_two": cfg}
