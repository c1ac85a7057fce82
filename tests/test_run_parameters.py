"""``run`` gives its nodes exactly the parameters ``simulate`` resolves from the same flags
(issue 21 item 1): every override flag with one, two and three ``--config`` files. With two or
more ``--params-file`` rcl lets a file beat a later ``-p``, so the nodes get one resolved file
and nothing else. Fast: this inspects the node commands of a graph that is not started; the
graph test in test_graph_run_verb.py asks a running node."""

import os

import pytest

from deadzone_es_ros.cli import build_parser
from deadzone_es_ros.cli.verbs._common import experiment_from_args
from deadzone_es_ros.cli.verbs.run import build_graph
from deadzone_es_ros.core.parameters import check_parameters
from deadzone_es_ros.io.parameter_files import parse_parameter_yaml
from tests.paths import CLMOESP, PHYSICAL, ROOT

FAST = os.path.join(ROOT, "config", "fast.yaml")
REALTIME = os.path.join(ROOT, "config", "realtime.yaml")
CONFIGS = {1: (PHYSICAL,), 2: (PHYSICAL, FAST), 3: (PHYSICAL, CLMOESP, FAST)}
#: flag, its value, the parameter it sets and the value simulate must resolve
FLAGS = [
    (("--model", "clmoesp"), "plant.model", "clmoesp"),
    (("--t-end", "40"), "simulation.t_end", 40.0),
    (("--es-start", "25"), "extremum_seeker.start_time", 25.0),
    (("--delta-hat0", "0.75"), "extremum_seeker.delta_hat_initial", 0.75),
    (("--K", "2.5"), "extremum_seeker.gain", 2.5),
    (("--set", "simulation.t_end:=400.0"), "simulation.t_end", 400.0),
    (("--set", "extremum_seeker.hold_max=4"), "extremum_seeker.hold_max", 4),
]
#: what the graph itself sets for its nodes (simulate has no graph)
GRAPH_SETTINGS = ("mode", "observers", "match_timeout", "observer_nodes")


def _node_parameters(argv, tmp_path):
    """{process: the parameters its command gives it}, each command checked to carry one
    parameter file and no -p (nothing a later source could lose against)."""
    args = build_parser().parse_args(["run", "--log-dir", str(tmp_path), *argv])
    graph = build_graph(args)
    got = {}
    for process in graph.node_processes:
        cmd = graph.command(process)
        ros_args = cmd[cmd.index("--ros-args"):]
        assert ros_args.count("--params-file") == 1 and "-p" not in ros_args, cmd
        with open(ros_args[ros_args.index("--params-file") + 1], encoding="utf-8") as handle:
            got[process] = check_parameters(parse_parameter_yaml(handle.read()))
    return got


def _simulate_parameters(argv):
    return dict(experiment_from_args(build_parser().parse_args(["simulate", *argv])).parameters)


def _same_as_simulate(argv, tmp_path, mode="lockstep"):
    expected = _simulate_parameters(argv)
    for process, params in _node_parameters(["--mode", mode, *argv], tmp_path).items():
        assert params["mode"] == mode
        for name in GRAPH_SETTINGS:
            params.pop(name)
            expected.pop(name, None)
        assert params == expected, (process, {k: (params[k], expected.get(k)) for k in params
                                              if params[k] != expected.get(k)})
    return expected


@pytest.mark.parametrize("files", sorted(CONFIGS))
@pytest.mark.parametrize("flag, name, value", FLAGS, ids=[" ".join(f[0]) for f in FLAGS])
def test_run_nodes_get_the_parameters_simulate_resolves_for_every_flag(tmp_path, files, flag, name, value):
    argv = [arg for path in CONFIGS[files] for arg in ("--config", path)] + list(flag)
    assert _same_as_simulate(argv, tmp_path)[name] == value


@pytest.mark.parametrize("files", sorted(CONFIGS))
def test_run_nodes_get_the_parameters_simulate_resolves_with_every_flag_at_once(tmp_path, files):
    """The issue's case and more: the flags beat --set, --set beats every file."""
    argv = [arg for path in CONFIGS[files] for arg in ("--config", path)]
    argv += ["--set", "simulation.t_end:=400.0", "--set", "extremum_seeker.probe_step:=0.25",
             "--t-end", "40", "--es-start", "25", "--delta-hat0", "0.75", "--K", "2.5", "--model", "physical"]
    expected = _same_as_simulate(argv, tmp_path)
    assert expected["simulation.t_end"] == 40.0 and expected["extremum_seeker.start_time"] == 25.0
    assert expected["extremum_seeker.probe_step"] == 0.25


def test_run_without_config_and_in_real_time_gives_simulate_s_parameters(tmp_path):
    _same_as_simulate(["--t-end", "3"], tmp_path / "none")
    _same_as_simulate(["--config", PHYSICAL, "--config", REALTIME, "--t-end", "3"], tmp_path / "rt", mode="realtime")


def test_params_prints_the_file_run_gives_its_nodes(tmp_path, capsys):
    """`deadzone-es params` with the same files, --set and flags: the one file a plain
    `ros2 run … --params-file` needs for the same precedence (docs/parameters.md)."""
    from deadzone_es_ros.cli import main

    argv = ["--config", PHYSICAL, "--config", FAST, "--t-end", "40", "--set", "extremum_seeker.gain:=0.5"]
    assert main(["params", *argv]) == 0
    printed = check_parameters(parse_parameter_yaml(capsys.readouterr().out))
    nodes = _node_parameters(argv, tmp_path)["plant"]
    for name in GRAPH_SETTINGS:
        printed.pop(name), nodes.pop(name)
    assert printed == nodes == {k: v for k, v in _simulate_parameters(argv).items() if k not in GRAPH_SETTINGS}
    assert printed["simulation.t_end"] == 40.0 and printed["extremum_seeker.gain"] == 0.5


@pytest.mark.parametrize("value", ["simulation.t_end", "=1.0", "simulation.t_end:=~", "x:=[1, "])
def test_set_without_a_value_is_one_line_and_exit_2(value, capsys):
    from deadzone_es_ros.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["params", "--set", value])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--set" in err and len(err.strip().splitlines()) == 1, err


def test_set_of_an_unknown_parameter_names_it(capsys):
    from deadzone_es_ros.cli import main

    assert main(["params", "--set", "simulation.t_edn:=4.0"]) == 2
    assert "did you mean 'simulation.t_end'" in capsys.readouterr().err
