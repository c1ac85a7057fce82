"""Configuration: one source, validated, with messages that name the parameter."""

import pytest

from deadzone_es_ros.core.errors import ConfigError
from deadzone_es_ros.io.parameter_files import load_config, load_parameter_files, parse_parameter_yaml

from .cli import cli
from .paths import CLMOESP, PHYSICAL, ROOT


def _overlay(tmp_path, body: str) -> str:
    path = tmp_path / "overlay.yaml"
    path.write_text("/**:\n  ros__parameters:\n" + body)
    return str(path)


def test_thesis_defaults_come_from_the_parameter_file():
    config = load_config([PHYSICAL])
    s = config.seeker
    assert (s.amplitude, s.period, s.gain, s.phase, s.cost_window) == (1 / 16, 1800, 3.0, 100, 180)
    assert s.start_step == 20_000 and config.plant.true_dead_zone == 2.0 and config.sample_time == 0.01
    assert config.controller.measurement_noise_cov == 1e-4 and config.controller.process_noise_cov == 1.0


def test_overlay_files_override_earlier_ones_like_repeated_params_files():
    config = load_config([PHYSICAL, CLMOESP])
    assert config.plant.model == "clmoesp" and config.seeker.gain == 1.0


@pytest.mark.parametrize("body, name", [
    ("    model: wheelie\n", "plant.model"),
    ("    plant:\n      model: wheelie\n", "plant.model"),
    ("    extremum_seeker:\n      period: 180\n", "extremum_seeker.period"),
    ("    extremum_seeker:\n      cost_window: 180.5\n", "extremum_seeker.cost_window"),
    ("    extremum_seeker:\n      amplitude: 0.0\n", "extremum_seeker.amplitude"),
    ("    extremum_seeker:\n      amplitude: -0.1\n", "extremum_seeker.amplitude"),
    ("    sample_time: 0.0\n", "sample_time"),
    ("    true_dead_zone: .nan\n", "true_dead_zone"),
    ("    extremum_seeker:\n      gain: .inf\n", "extremum_seeker.gain"),
    ("    extremum_seeker:\n      period: 'many'\n", "extremum_seeker.period"),
    ("    controller:\n      estimator_form: sideways\n", "controller.estimator_form"),
    ("    made_up: 1\n", "made_up"),
    ("    extremum_seeker:\n      gain: 3\n", "extremum_seeker.gain"),           # rcl would type it int
    ("    physical:\n      initial_state: [1, 0.0, 0.0, 0.0]\n", "physical.initial_state"),
    ("    extremum_seeker:\n      delta_hat_initial: 50.0\n", "extremum_seeker.delta_hat_initial"),
])
def test_bad_value_is_refused_with_a_message_naming_the_parameter(tmp_path, body, name):
    with pytest.raises(ConfigError, match=f"'{name}'"):
        load_config([PHYSICAL, _overlay(tmp_path, body)])


def test_a_key_missing_from_the_file_takes_the_thesis_default(tmp_path):
    path = _overlay(tmp_path, "    sample_time: 0.01\n")
    assert load_config([path]).plant.true_dead_zone == 2.0


def test_current_estimator_with_the_feedthrough_model_is_refused(tmp_path):
    from deadzone_es_ros.core.loop import build_controller
    config = load_config([PHYSICAL, CLMOESP, _overlay(tmp_path, "    controller:\n      estimator_form: current\n")])
    with pytest.raises(ConfigError, match="controller.estimator_form"):
        build_controller(config)


def test_file_without_ros_parameters_is_refused():
    with pytest.raises(ConfigError, match="ros__parameters"):
        parse_parameter_yaml("a: 1\n", "x.yaml")


def test_yaml_1_1_booleans_are_not_mistaken_for_strings():
    # rcl reads YAML 1.1, where an unquoted `no` is a boolean: our loader agrees and refuses it.
    with pytest.raises(ConfigError, match="'controller.kalman_input'"):
        flat = parse_parameter_yaml("/**:\n  ros__parameters:\n    controller:\n      kalman_input: no\n")
        from deadzone_es_ros.core.parameters import SPECS, check_value
        check_value(SPECS["controller.kalman_input"], flat["controller.kalman_input"])


@pytest.mark.parametrize("args, name", [
    (["--model", "clmoesp", "--t-end", "-5"], "simulation.t_end"),
    (["--K", "nan"], "extremum_seeker.gain"),
])
def test_cli_reports_bad_values_in_one_line_without_traceback(args, name):
    proc = cli("simulate", "--config", PHYSICAL, *args, cwd=ROOT)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert f"'{name}'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_cli_reports_a_missing_config_file_clearly(tmp_path):
    proc = cli("simulate", "--config", str(tmp_path / "nope.yaml"))
    assert proc.returncode == 2 and "cannot read configuration" in proc.stderr and "Traceback" not in proc.stderr


def test_every_parameter_has_a_default_that_passes_its_own_check():
    from deadzone_es_ros.core.parameters import PARAMETERS, check_value
    for spec in PARAMETERS:
        check_value(spec, list(spec.default) if isinstance(spec.default, tuple) else spec.default)


def test_params_file_printed_from_the_table_reads_back_as_the_defaults():
    from deadzone_es_ros.core.parameters import defaults
    from deadzone_es_ros.io.parameter_files import parameter_file_text
    assert load_config([]).parameters == parse_and_check(parameter_file_text())
    assert parse_and_check(parameter_file_text()) == defaults()


def parse_and_check(text):
    from deadzone_es_ros.core.config import build_config
    return build_config(parse_parameter_yaml(text)).parameters


def test_a_parameter_file_needs_only_the_keys_it_changes(tmp_path):
    path = tmp_path / "k.yaml"
    path.write_text("/**:\n  ros__parameters:\n    extremum_seeker:\n      gain: 1.5\n")
    config = load_config([str(path)])
    assert config.seeker.gain == 1.5 and config.seeker.period == 1800 and config.plant.model == "physical"


def test_the_old_name_model_still_selects_the_plant_model():
    from deadzone_es_ros.core.config import build_config
    config = build_config({"model": "clmoesp"})
    assert config.plant.model == "clmoesp" and config.controller.design_model == "clmoesp"


def test_design_model_defaults_to_the_plant_model_and_can_differ():
    from deadzone_es_ros.core.config import build_config
    assert build_config({}).controller.design_model == "physical"
    config = build_config({"plant.model": "physical", "controller.design_model": "clmoesp"})
    assert (config.plant.model, config.controller.design_model) == ("physical", "clmoesp")


def test_an_unknown_parameter_is_refused_with_a_suggestion():
    from deadzone_es_ros.core.config import build_config
    with pytest.raises(ConfigError, match="'tilt_limti' is unknown.*did you mean 'tilt_limit'"):
        build_config({"tilt_limti": 0.5})


def test_a_parameter_file_written_from_the_table_names_each_group_once_and_keeps_every_value():
    """A group whose parameters are not together in the table (plant.model, later plant.substeps)
    is still one YAML mapping: a repeated 'plant:' key would hide the first block's values."""
    import re

    from deadzone_es_ros.core.parameters import PARAMETERS
    from deadzone_es_ros.io.parameter_files import parameter_file_text

    values = {spec.name: spec.default for spec in PARAMETERS}
    values["plant.model"] = "clmoesp"
    text = parameter_file_text(values)
    for depth in range(3):
        keys = re.findall(rf"^    {'  ' * depth}([a-z_]+):$", text, re.M)
        assert len(keys) == len(set(keys)), keys
    parsed = parse_parameter_yaml(text)
    assert set(parsed) == set(values)
    for name, value in values.items():
        assert (list(parsed[name]) if isinstance(value, tuple) else parsed[name]) == \
            (list(value) if isinstance(value, tuple) else value), name
