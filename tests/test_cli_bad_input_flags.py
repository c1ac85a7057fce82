"""Every flag of every verb (issue 21.6): a bad value is one line naming it and exit status 2,
checked before any work (nothing on stdout: no table, no result), never a traceback. One table
over all verbs and flags, run in-process (``main(argv)``): the process boundary is not what is
tested here (tests/test_cli_bad_input.py runs some of these as processes). A second test checks
that the table covers every option of every verb the parser has."""

import argparse

import pytest

from deadzone_es_ros.cli import build_parser, main

from .paths import ROOT

FIXTURE = f"{ROOT}/tests/fixtures/bag_v0_1_0"
ID = ("identify", FIXTURE, "--out", "{tmp}/m.yaml")

#: (argv, words the one line must contain); {tmp}: a fresh directory, {file}: a plain file in it
CASES = [
    # simulate / run: the experiment flags
    (("simulate", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("simulate", "--model", "bogus"), ("--model", "invalid choice")),
    (("simulate", "--t-end", "nan"), ("simulation.t_end",)),
    (("simulate", "--es-start", "inf"), ("extremum_seeker.start_time",)),
    (("simulate", "--delta-hat0", "1e9"), ("extremum_seeker.delta_hat_initial",)),
    (("simulate", "--K", "-1"), ("extremum_seeker.gain",)),
    (("simulate", "--t-end", "1", "--json", "{tmp}"), ("--json", "is a directory")),
    (("simulate", "--t-end", "1", "--out", "{file}"), ("--out",)),
    (("run", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("run", "--model", "bogus"), ("--model", "invalid choice")),
    (("run", "--t-end", "-1"), ("simulation.t_end",)),
    (("run", "--es-start", "nan"), ("extremum_seeker.start_time",)),
    (("run", "--delta-hat0", "nan"), ("extremum_seeker.delta_hat_initial",)),
    (("run", "--K", "nan"), ("extremum_seeker.gain",)),
    (("run", "--t-end", "1", "--json", "{tmp}"), ("--json", "is a directory")),
    (("run", "--mode", "bogus"), ("--mode", "invalid choice")),
    (("run", "--t-end", "1", "--record", FIXTURE), ("--record", "already exists")),
    (("run", "--t-end", "1", "--out", "{file}"), ("--out",)),
    (("run", "--t-end", "1", "--log-dir", "{file}/x"), ("--log-dir",)),
    (("run", "--t-end", "1", "--namespace", "bad ns"), ("--namespace",)),
    (("run", "--t-end", "1", "--match-timeout", "abc"), ("--match-timeout",)),
    (("run", "--t-end", "1", "--match-timeout", "nan"), ("--match-timeout",)),
    (("run", "--t-end", "1", "--match-timeout", "-1"), ("--match-timeout",)),
    # params / reproduce
    (("params", "--config", "{file}"), ("ros__parameters",)),
    (("params", "--node", "a: b"), ("--node",)),
    (("reproduce", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("reproduce", "--clmoesp", "{tmp}/none.yaml"), ("cannot read configuration",)),
    # bench offline
    (("bench", "offline", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("bench", "offline", "--t-end", "-1"), ("simulation.t_end",)),
    (("bench", "offline", "--t-end", "1e308"), ("simulation.t_end",)),
    (("bench", "offline", "--batch", "-1"), ("--batch", "-1")),
    (("bench", "offline", "--batch", "0"), ("--batch",)),
    (("bench", "offline", "--batch", "x"), ("--batch", "invalid int")),
    (("bench", "offline", "--repeat", "0"), ("--repeat",)),
    (("bench", "offline", "--repeat", "-3"), ("--repeat",)),
    (("bench", "offline", "--json", "{tmp}"), ("--json", "is a directory")),
    (("bench", "offline", "--json", "{file}/x.json"), ("--json",)),
    # bench es
    (("bench", "es", "--estimators", "bogus"), ("--estimators", "'bogus' is not one of")),
    (("bench", "es", "--estimators", ","), ("--estimators", "at least one")),
    (("bench", "es", "--models", "bogus"), ("--models", "'bogus' is not one of", "physical")),
    (("bench", "es", "--starts", "a,b"), ("--starts", "comma-separated numbers")),
    (("bench", "es", "--starts", "nan"), ("--starts", "nan", "not a finite number")),
    (("bench", "es", "--starts", "0,inf"), ("--starts", "inf")),
    (("bench", "es", "--starts", "1e9"), ("--starts", "extremum_seeker.delta_hat_initial")),
    (("bench", "es", "--es-time", "-5"), ("--es-time", "-5")),
    (("bench", "es", "--es-time", "0"), ("--es-time",)),
    (("bench", "es", "--es-time", "nan"), ("--es-time",)),
    (("bench", "es", "--es-time", "1e308"), ("simulation.t_end",)),
    (("bench", "es", "--json", "{tmp}"), ("--json", "is a directory")),
    (("bench", "es", "--json", "/proc/no/such/dir/es.json"), ("--json", "cannot create")),
    # bench graph
    (("bench", "graph", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("bench", "graph", "--lockstep-t-end", "-1"), ("--lockstep-t-end",)),
    (("bench", "graph", "--lockstep-t-end", "1e308"), ("--lockstep-t-end",)),
    (("bench", "graph", "--realtime-seconds", "nan"), ("--realtime-seconds",)),
    (("bench", "graph", "--pings", "-1"), ("--pings",)),
    (("bench", "graph", "--pings", "0"), ("--pings",)),
    (("bench", "graph", "--json", "{tmp}"), ("--json", "is a directory")),
    (("bench", "graph", "--histogram", "{tmp}"), ("--histogram", "is a directory")),
    (("bench", "graph", "--realtime-priority", "1000"), ("realtime.priority",)),
    (("bench", "graph", "--probe-period-us", "5"), ("--probe-period-us",)),
    # bench profile
    (("bench", "profile", "--config", "{tmp}/none.yaml", "--t-end", "1"), ("cannot read configuration",)),
    (("bench", "profile", "--t-end", "-1"), ("--t-end",)),
    (("bench", "profile", "--rate", "0"), ("--rate",)),
    (("bench", "profile", "--keep", "{file}/x"), ("--keep",)),
    # bench restart
    (("bench", "restart", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("bench", "restart", "--repeats", "-1"), ("--repeats",)),
    (("bench", "restart", "--nodes", "plant,bogus"), ("--nodes", "bogus")),
    (("bench", "restart", "--json", "{tmp}"), ("--json", "is a directory")),
    # study
    (("study", "bogus"), ("invalid choice",)),
    (("study", "K", "--model", "bogus"), ("--model", "invalid choice")),
    (("study", "K", "--values", "a,b", "--out", "{tmp}/d"), ("--values",)),
    (("study", "K", "--estimator", "bogus", "--t-end", "1", "--out", "{tmp}/d"), ("bogus",)),
    (("study", "K", "--config", "{tmp}/none.yaml", "--out", "{tmp}/d"), ("cannot read configuration",)),
    (("study", "K", "--t-end", "nan", "--out", "{tmp}/d"), ("simulation.t_end",)),
    (("study", "a", "--K", "nan", "--t-end", "1", "--out", "{tmp}/d"), ("extremum_seeker.gain",)),
    (("study", "K", "--out", "{file}", "--t-end", "1"), ("--out",)),
    # replay
    (("replay", "{tmp}/no_such_bag"), ("does not exist",)),
    (("replay", FIXTURE, "--rate", "nan"), ("--rate",)),
    (("replay", FIXTURE, "--topics", "/nope"), ("/nope",)),
    (("replay", FIXTURE, "--start-offset", "-1"), ("--start-offset",)),
    (("replay", FIXTURE, "--wait-for-subscribers", "-1"), ("--wait-for-subscribers",)),
    (("replay", FIXTURE, "--wait-for-subscribers", "1", "--wait-timeout", "nan"), ("--wait-timeout",)),
    (("replay", FIXTURE, "--namespace", "1robot"), ("--namespace",)),
    # monitor
    (("monitor", "list", "--wait", "nan"), ("--wait",)),
    (("monitor", "list", "--namespace", "bad ns"), ("--namespace",)),
    (("monitor", "hz", "/theta", "--window", "0"), ("--window",)),
    (("monitor", "hz", "/theta", "--duration", "-1"), ("--duration",)),
    (("monitor", "hz", "/theta", "--namespace", "1robot"), ("--namespace",)),
    (("monitor", "hz", "--duration", "1"), ("TOPIC", "required")),
    (("monitor", "echo", "/theta", "--count", "-1"), ("--count",)),
    (("monitor", "echo", "/theta", "--duration", "nan"), ("--duration",)),
    (("monitor", "echo", "/theta", "--namespace", "bad ns"), ("--namespace",)),
    (("monitor", "echo"), ("TOPIC", "required")),
    (("monitor", "dashboard", "--duration", "0"), ("--duration",)),
    (("monitor", "dashboard", "--refresh", "nan"), ("--refresh",)),
    (("monitor", "dashboard", "--namespace", "1robot"), ("--namespace",)),
    # plot / summarize
    (("plot", "{tmp}/no_such_bag"), ("does not exist",)),
    (("plot", FIXTURE, "--namespace", "/robot9", "--out", "{tmp}/p.png"), ("/robot9",)),
    (("plot", FIXTURE, "--out", "{tmp}/p.xyz"), ("--out", "format 'xyz'")),
    (("summarize", "{file}"), ("not a readable MCAP file",)),
    (("summarize", FIXTURE, "--namespace", "/robot9"), ("/robot9",)),
    (("summarize", FIXTURE, "--json", "{tmp}"), ("--json", "is a directory")),
    # identify
    (("identify", "{tmp}/no_such.csv", "--out", "{tmp}/m.yaml"), ("does not exist",)),
    ((*ID, "--order", "-1"), ("--order",)),
    ((*ID, "--block-rows", "0"), ("--block-rows",)),
    ((*ID, "--validate", "1.5"), ("--validate",)),
    ((*ID, "--method", "bogus"), ("--method", "invalid choice")),
    ((*ID, "--horizon", "1e308"), ("--horizon", "1e+308")),
    ((*ID, "--horizon", "-2"), ("--horizon",)),
    ((*ID, "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("identify", FIXTURE, "--out", "{tmp}"), ("--out", "is a directory")),
    ((*ID, "--plot", "{tmp}/i.xyz"), ("--plot", "format 'xyz'")),
    ((*ID, "--json", "{tmp}"), ("--json", "is a directory")),
    # --set, run --plant, params' flags (the experiment flags resolve as simulate's)
    (("simulate", "--set", "nonsense"), ("--set", "NAME:=VALUE")),
    (("simulate", "--set", "bogus.name:=1"), ("bogus.name", "unknown")),
    (("run", "--set", "simulation.t_end:=abc"), ("simulation.t_end",)),
    (("run", "--plant", "moon"), ("--plant", "invalid choice")),
    (("params", "--set", "x"), ("--set", "NAME:=VALUE")),
    (("params", "--model", "bogus"), ("--model", "invalid choice")),
    (("params", "--t-end", "nan"), ("simulation.t_end",)),
    (("params", "--es-start", "inf"), ("extremum_seeker.start_time",)),
    (("params", "--delta-hat0", "1e9"), ("extremum_seeker.delta_hat_initial",)),
    (("params", "--K", "-1"), ("extremum_seeker.gain",)),
    # bench es --cases, bench recorder-stop
    (("bench", "es", "--cases", "bogus"), ("--cases", "bogus")),
    (("bench", "recorder-stop", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("bench", "recorder-stop", "--repeats", "0"), ("--repeats",)),
    (("bench", "recorder-stop", "--record-s", "-1"), ("--record-s",)),
    (("bench", "recorder-stop", "--signal", "SIGFOO"), ("--signal", "invalid choice")),
    (("bench", "recorder-stop", "--json", "{tmp}"), ("--json", "is a directory")),
    # monitor foxglove
    (("monitor", "foxglove", "--host", "999.1.1.1", "--duration", "1"), ("999.1.1.1",)),
    (("monitor", "foxglove", "--port", "70000"), ("--port",)),
    (("monitor", "foxglove", "--duration", "-1"), ("--duration",)),
    (("monitor", "foxglove", "--namespace", "bad ns"), ("--namespace",)),
    # check-driver
    (("check-driver", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("check-driver", "--namespace", "bad ns"), ("--namespace",)),
    (("check-driver", "--measure", "-1"), ("--measure",)),
    (("check-driver", "--step", "nan"), ("--step",)),
    (("check-driver", "--silence", "0"), ("--silence",)),
    (("check-driver", "--off-tolerance", "-1"), ("--off-tolerance",)),
    (("check-driver", "--wait", "-5"), ("--wait",)),
    (("check-driver", "--json", "{tmp}"), ("--json", "is a directory")),
    # bench controller-kill
    (("bench", "controller-kill", "--runs", "0"), ("--runs",)),
    (("bench", "controller-kill", "--config", "{tmp}/none.yaml"), ("cannot read configuration",)),
    (("bench", "controller-kill", "--json", "{tmp}"), ("--json", "is a directory")),
    (("bench", "controller-kill", "--seed", "x"), ("--seed", "invalid int")),
    (("bench", "controller-kill", "--on-command-loss", "bogus"), ("--on-command-loss", "invalid choice")),
]

#: options that take no value (nothing to get wrong) and the parser's own
_NO_VALUE = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction)


def _ids(case):
    return " ".join(case[0])[:70]


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("not a directory\n")
    return path


@pytest.mark.parametrize("argv, words", CASES, ids=[_ids(c) for c in CASES])
def test_a_bad_value_of_any_flag_is_one_line_and_exit_2_before_any_work(argv, words, tmp_path, a_file, capsys):
    argv = [a.format(tmp=tmp_path, file=a_file) for a in argv]
    try:
        status = main(argv)
    except SystemExit as exc:           # argparse's own refusals
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2, (status, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, err
    assert out == "", out               # checked before any work: no table, no partial result


def _options(parser, path=()):
    """(verb path, option) for every option that takes a value, of every verb and sub-verb."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, path + (name,))
        elif not isinstance(action, _NO_VALUE):
            yield path, action.option_strings[-1] if action.option_strings else action.dest


def test_the_table_has_a_bad_value_for_every_flag_of_every_verb():
    covered = set()
    for argv, _ in CASES:
        verb = tuple(argv[:2]) if argv[0] in ("bench", "monitor") else (argv[0],)
        named = {a for a in argv if a.startswith("--")}
        covered |= {(verb, flag) for flag in named}
        if argv[0] in ("bench", "monitor") and argv[1] in ("hz", "echo") and len(argv) <= 4:
            covered.add((verb, "topics" if argv[1] == "hz" else "topic"))
    positional = {("study",): "param", ("replay",): "bag", ("plot",): "bag", ("summarize",): "bag",
                  ("identify",): "bag", ("monitor", "hz"): "topics", ("monitor", "echo"): "topic"}
    covered |= set(positional.items())
    missing = sorted(f"{' '.join(path)} {flag}" for path, flag in _options(build_parser())
                     if (path, flag) not in covered)
    assert not missing, missing
