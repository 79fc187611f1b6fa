"""Strict configuration loading: every bad input names its key and its source."""

from __future__ import annotations

from pathlib import Path

import pytest

from offboard.cli import main
from offboard.conf import ConfigError
from offboard.scenario import DEFAULT_SCENARIO, load_scenario


def _scenario_with(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_SCENARIO.read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_unknown_key_names_key_file_and_suggestion(tmp_path: Path) -> None:
    path = _scenario_with(tmp_path, "controller:\n", "contoller:\n")
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and "'contoller'" in msg and "did you mean 'controller'" in msg


def test_nested_unknown_key_in_gains(tmp_path: Path) -> None:
    path = _scenario_with(tmp_path, "z:     {c: 3.0,", "z:     {cc: 3.0,")
    with pytest.raises(ConfigError, match=r"bad\.yaml: controller\.gains\.z\.cc: unknown key 'cc'"):
        load_scenario(path)


def test_wrong_type_from_set_names_the_set() -> None:
    with pytest.raises(ConfigError, match=r"--set plant\.mass_kg=heavy: plant\.mass_kg: expected a number"):
        load_scenario(sets=["plant.mass_kg=heavy"])


def test_out_of_range_value() -> None:
    with pytest.raises(ConfigError, match=r"plant\.mass_kg: must be > 0, got -1"):
        load_scenario(sets=["plant.mass_kg=-1"])


def test_bool_is_not_a_number() -> None:
    with pytest.raises(ConfigError, match="expected a number"):
        load_scenario(sets=["sim.duration_s=true"])


def test_unknown_disturbance_kind_and_channel() -> None:
    with pytest.raises(ConfigError, match=r"disturbance\[0\]\.kind: unknown kind 'wind'"):
        load_scenario(sets=["disturbance=[{kind: wind, channels: [x]}]"])
    with pytest.raises(ConfigError, match=r"disturbance\[0\]\.channels\[0\]: 'up' is not one of"):
        load_scenario(sets=["disturbance=[{kind: constant, channels: [up], value: 1}]"])


def test_unknown_variant() -> None:
    with pytest.raises(ConfigError, match="unknown variant 'lqr'"):
        load_scenario(sets=["controller.variant=lqr"])


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")
    bad = tmp_path / "syntax.yaml"
    bad.write_text("sim: [unclosed\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_scenario(bad)


def test_set_syntax_errors() -> None:
    with pytest.raises(ConfigError, match=r"expected dotted\.key=VALUE"):
        load_scenario(sets=["plant.mass_kg"])
    with pytest.raises(ConfigError, match=r"expected dotted\.key=VALUE"):
        load_scenario(sets=["plant..mass_kg=1"])


def test_control_period_must_be_a_multiple_of_the_plant_step() -> None:
    with pytest.raises(ConfigError, match="whole multiple"):
        load_scenario(sets=["sim.control_dt_s=0.0015"])


def test_plant_and_controller_model_are_separate() -> None:
    sc = load_scenario(sets=["plant.mass_kg=2.5", "plant.ixx_kg_m2=0.008"])
    assert sc.plant.mass_kg == 2.5 and sc.plant.ixx_kg_m2 == 0.008
    assert sc.controller.model.mass_kg == 2.0 and sc.controller.model.ixx_kg_m2 == 6.114e-3


def test_set_mapping_and_list_values() -> None:
    sc = load_scenario(sets=["disturbance=[{kind: constant, channels: [z], value: 0.5}]",
                             "controller.adaptation={delta_max: 3.0}"])
    assert len(sc.disturbance) == 1 and sc.disturbance[0].kind == "constant"
    assert sc.controller.adaptation.delta_max == 3.0
    assert sc.controller.adaptation.dead_zone == 0.01  # sibling keys kept from defaults.yaml


def test_variant_presets_apply() -> None:
    paper = load_scenario(sets=["controller.variant=paper"]).controller
    assert paper.switching == "sign" and paper.adaptation.delta_max is None
    assert not paper.limits.enabled and not paper.prefilter.enabled
    sbc = load_scenario(sets=["controller.variant=sbc"]).controller
    assert not sbc.ndo_enabled and sbc.switching == "tanh"


def test_cli_reports_config_errors_with_exit_code_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["paper", "--scenario", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err
    assert "missing.yaml: file not found" in err and "Traceback" not in err
    code = main(["paper", "--set", "plant.mass_kg=x", "--out", str(tmp_path / "o")])
    assert code == 2


def test_a_file_read_again_is_parsed_once_and_handed_out_as_a_fresh_tree(tmp_path) -> None:
    from offboard import conf

    p = tmp_path / "c.yaml"
    p.write_text("a: {b: [1, 2]}\n")
    first = conf.read_yaml(p)
    first["a"]["b"].append(3)  # the caller's own tree: layers merge into it
    assert conf.read_yaml(p) == {"a": {"b": [1, 2]}}
    assert (str(p), "a: {b: [1, 2]}\n") in conf._PARSED  # kept by path and text
    p.write_text("a: {b: [4]}\n")  # an edited file is parsed again
    assert conf.read_yaml(p) == {"a": {"b": [4]}}
    p.write_text("a: [unclosed\n")
    with pytest.raises(ConfigError):
        conf.read_yaml(p)
