"""Contest configuration: defaults from the thesis, TOML loading, bad values named."""

from __future__ import annotations

import pytest

from sim.config import ConfigError, ContestConfig, config_from_dict, read_config

pytestmark = pytest.mark.cpu  # computes only: the background lane of `make test` (tests/lanes.py)


def test_defaults_are_the_thesis_trial():
    cfg = ContestConfig()
    assert cfg.steps == 600 and cfg.step_s == 0.1 and cfg.duration_s == pytest.approx(60.0)
    assert cfg.arena_width_cm == (225.0, 425.0) and cfg.arena_height_cm == (180.0, 380.0)
    assert cfg.substeps == 5 and cfg.semantics == "cpl" and cfg.breakage == "off"


def test_toml_contest_table(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text('[contest]\nsteps = 100\narena_width_cm = 325\nsemantics = "float"\n'
                 'obstacles = [{center_cm = [100, 80], size_cm = [30, 30]}]\n')
    cfg = read_config(p)
    assert cfg.steps == 100 and cfg.arena_width_cm == (325.0, 325.0) and cfg.semantics == "float"
    assert cfg.obstacles[0].size_cm == (30.0, 30.0)


@pytest.mark.parametrize("doc, field", [
    ({"steps": 0}, "steps"), ({"steps": 1.5}, "steps"), ({"semantics": "fixed"}, "semantics"),
    ({"physics_dt_s": 0.3}, "physics_dt_s"), ({"arena_width_cm": [300, 200]}, "arena_width_cm"),
    ({"ir_cone_rays": 3}, "ir_cone_rays"), ({"breakage": "sometimes"}, "breakage"), ({"colour": "red"}, "colour"),
    ({"obstacles": [{"center_cm": [1, 2]}]}, "obstacles[0]"),
    ({"drive_kv_turn": [40, 4]}, "drive_kv_turn"), ({"drive_kv_turn": [0, 4]}, "drive_kv_turn"),
    ({"drive_kv_turn": ["a", 4]}, "drive_kv_turn"), ({"drive_kv_turn": -1}, "drive_kv_turn"),
    ({"drive_kv_turn": [4, 40, 400]}, "drive_kv_turn"),
    ({"wall_friction": -0.1}, "wall_friction"), ({"wall_friction": 2.5}, "wall_friction"),
    ({"wall_friction": "none"}, "wall_friction"), ({"wall_friction": True}, "wall_friction"),
    ({"wall_friction": 0.0001}, "wall_friction"),
])
def test_bad_values_name_file_and_field(doc, field):
    with pytest.raises(ConfigError) as e:
        config_from_dict({"contest": doc}, "exp.toml")
    assert "exp.toml" in str(e.value) and field in str(e.value)


def test_the_yaw_gain_is_a_number_or_a_range_and_keeps_its_form_through_the_table(tmp_path):
    """`drive_kv_turn` (the yaw servos' gain) takes [low, high] as the arena's sides do; a
    number stays a number, so a stored run's table reads back as it was written."""
    p = tmp_path / "exp.toml"
    p.write_text("[contest]\ndrive_kv_turn = [4, 40]\n")
    cfg = read_config(p)
    assert cfg.drive_kv_turn == (4.0, 40.0)
    assert config_from_dict(cfg.to_dict()) == cfg and cfg.to_dict()["drive_kv_turn"] == [4.0, 40.0]
    plain = config_from_dict({"drive_kv_turn": 12})
    assert plain.drive_kv_turn == 12.0 and plain.to_dict()["drive_kv_turn"] == 12.0


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        read_config(tmp_path / "missing.toml")
    p = tmp_path / "bad.toml"
    p.write_text("[contest\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_config(p)
