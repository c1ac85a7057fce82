"""A signal inside a section the CLI defers it in (import rclpy, rclpy.init, the verb's node)
ends the verb as the signal does once the section is over, never as what it broke."""

import os
import signal

import pytest

from deadzone_es_ros import cli


@pytest.fixture
def cli_handlers():
    previous = cli._terminate_like_ctrl_c()
    yield
    for signum, handler in previous.items():
        signal.signal(signum, handler)


def test_a_sigterm_inside_the_section_is_raised_when_it_ends_not_inside(cli_handlers):
    reached = []
    with pytest.raises(cli.Terminated) as caught:
        with cli.signals_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            reached.append("after the signal")       # the section ran on
    assert reached == ["after the signal"] and caught.value.signum == signal.SIGTERM


def test_what_the_signal_broke_inside_the_section_gives_way_to_the_signal(cli_handlers):
    with pytest.raises(KeyboardInterrupt) as caught:
        with cli.signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            raise RuntimeError("rcl_shutdown() was called")    # as rcl refuses the node
    assert not isinstance(caught.value, cli.Terminated)


def test_outside_a_section_a_sigterm_is_raised_at_once_and_an_error_without_a_signal_stays(cli_handlers):
    with pytest.raises(cli.Terminated):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(10**6):                       # the handler runs at the next bytecode
            pass
    with pytest.raises(RuntimeError, match="not a signal"):
        with cli.signals_deferred():
            raise RuntimeError("not a signal")
