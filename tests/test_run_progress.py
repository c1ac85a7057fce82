"""``deadzone-es run`` progress: one rewritten terminal line, else a plain line every 10 % (no ROS)."""

import io

import pytest

from deadzone_es_ros.cli.verbs.run import Progress, ProgressSteps, format_duration, format_progress


def test_terminal_line_has_bar_time_delta_hat_cost_speed_and_eta_within_width():
    line = format_progress(0.42, 420.0, 1000.0, 1.23456, 0.01234, 12.34, 83.0, width=80)
    assert line.startswith("[") and "]" in line
    bar = line[1:line.index("]")]
    assert set(bar) <= {"#", "."} and bar.count("#") == round(0.42 * len(bar))
    for part in (" 42%", "420.0/1000 s", "\u03b4\u0302 1.2346", "J 0.0123", "\u00d712.3", "ETA 1:23"):
        assert part in line, part
    assert len(line) <= 79 and "\n" not in line and "\r" not in line


@pytest.mark.parametrize("width", [20, 40, 60, 100, 300])
def test_terminal_line_never_wraps(width):
    line = format_progress(0.5, 500.0, 1000.0, 1.5, 0.02, 7.0, 71.0, width=width)
    assert len(line) <= width - 1


def test_plain_line_is_ascii_and_unknown_values_are_dashes():
    line = format_progress(0.1, 100.0, 1000.0, None, None, None, None)
    assert line.isascii() and "[" not in line
    assert " 10%" in line and "t = 100.0/1000 s" in line
    assert "delta_hat = -" in line and "J = -" in line and "ETA -" in line
    full = format_progress(1.0, 1000.0, 1000.0, 2.0612, 0.00341, 7.25, 0.0)
    assert "100%" in full and "delta_hat = 2.0612" in full and "x7.2 real time" in full and "ETA 0:00" in full


def test_fraction_is_clamped():
    assert "100%" in format_progress(1.7, 1700.0, 1000.0, 1.0, 1.0, 1.0, 0.0)
    assert "  0%" in format_progress(-0.5, 0.0, 1000.0, 1.0, 1.0, 1.0, None)
    line = format_progress(2.0, 2000.0, 1000.0, 1.0, 1.0, 1.0, 0.0, width=120)
    assert "." not in line[1:line.index("]")]


@pytest.mark.parametrize("seconds, text", [(None, "-"), (-1.0, "-"), (float("inf"), "-"), (0.0, "0:00"),
                                           (59.4, "0:59"), (83.0, "1:23"), (3725.0, "1:02:05")])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_steps_fire_once_per_tenth_even_when_a_poll_jumps():
    steps = ProgressSteps(0.1)
    fractions = [0.0, 0.05, 0.0999, 0.1, 0.1, 0.15, 0.35, 0.36, 0.5, 0.99, 1.0, 1.0, 1.2]
    fired = [f for f in fractions if steps.due(f)]
    assert fired == [0.1, 0.35, 0.5, 0.99, 1.0]


def test_steps_cover_a_whole_run_in_at_most_ten_lines():
    steps = ProgressSteps(0.1)
    fired = sum(steps.due(i / 28700) for i in range(28701))     # one poll per step of a 287 s run
    assert fired == 10


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_plain_progress_prints_every_10_percent_and_a_final_line():
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(1000.0, stream=out, tty=False, clock=clock)
    for sim in range(0, 451, 5):           # 0 .. 450 s of simulated time, 10 s of wall time per 50 s
        clock.now = 100.0 + sim / 5.0
        progress.update(float(sim), 1.0, 0.5)
    progress.update(455.0, 1.1, 0.4, final=True)    # e.g. interrupted at 45.5 %
    lines = out.getvalue().splitlines()
    assert [line.split("%")[0].strip() for line in lines] == ["10", "20", "30", "40", "46"]
    assert "\r" not in out.getvalue()
    assert "x5.0 real time" in lines[0] and "ETA 3:00" in lines[0]   # 900 s left at 5 x real time
    assert "delta_hat = 1.1000" in lines[-1]


def test_plain_progress_final_line_is_not_repeated_at_100_percent():
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(100.0, stream=out, tty=False, clock=clock)
    clock.now += 10.0
    progress.update(100.0, 2.0, 0.1)
    progress.update(100.0, 2.0, 0.1, final=True)
    assert len(out.getvalue().splitlines()) == 1


def test_terminal_progress_is_one_rewritten_line():
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(1000.0, stream=out, tty=True, clock=clock)
    for sim in (10.0, 20.0, 30.0):
        clock.now += 1.0
        progress.update(sim, 0.5, 0.2)
    progress.update(31.0, 0.5, 0.2, final=True)
    text = out.getvalue()
    assert text.count("\r") == 4 and text.count("\n") == 1 and text.endswith("\n")
    assert all(chunk.startswith("[") for chunk in text.split("\r")[1:])


def test_final_line_speed_ends_when_the_run_ends_not_after_the_stop():
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(1000.0, stream=out, tty=False, clock=clock)
    clock.now += 20.0
    progress.freeze()               # the run ends here; stopping the nodes takes another 10 s
    clock.now += 10.0
    progress.update(100.0, 1.0, 0.5, final=True)
    assert "x5.0 real time" in out.getvalue()


def test_plain_progress_prints_a_line_at_least_every_30_s_of_wall_time():
    """Issue 21 item 9: a run whose 10 % is a day still says where it is, off a terminal."""
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(1e7, stream=out, tty=False, clock=clock)
    for wall in range(0, 101):             # 100 s of wall time, polled every second, 1 s simulated each
        clock.now = 100.0 + wall
        progress.update(float(wall), 1.0, 0.5)
    lines = out.getvalue().splitlines()
    assert [line.split("t = ")[1].split("/")[0] for line in lines] == ["30.0", "60.0", "90.0"]


def test_wall_time_lines_restart_after_a_10_percent_line_and_also_come_when_the_run_is_stuck():
    out, clock = io.StringIO(), FakeClock()
    progress = Progress(100.0, stream=out, tty=False, clock=clock)
    clock.now += 29.0
    progress.update(0.0, None, None)       # 29 s: none
    clock.now += 11.0
    progress.update(0.0, None, None)       # 40 s and nothing simulated yet: a line says so
    clock.now += 20.0
    progress.update(10.0, 1.0, 0.5)        # 10 %: a line, and the 30 s count starts again
    clock.now += 20.0
    progress.update(12.0, 1.0, 0.5)        # 20 s after it: none
    clock.now += 10.0
    progress.update(13.0, 1.0, 0.5)        # 30 s: a line
    progress.update(13.5, 1.0, 0.5)        # at once after it: none
    lines = out.getvalue().splitlines()
    assert [line.split("t = ")[1].split("/")[0] for line in lines] == ["0.0", "10.0", "13.0"]


@pytest.mark.parametrize("cost, text", [(5.1e-8, "5.1e-08"), (0.0487, "0.0487"), (3.8e-9, "3.8e-09"),
                                        (1.23456, "1.23"), (0.0, "0")])
def test_progress_shows_j_with_three_significant_digits(cost, text):
    """Issue 22 item 6: J = 0.0000 once J < 1e-4 said nothing (5e-8 at the end of the main job)."""
    plain = format_progress(1.0, 1000.0, 1000.0, 2.0, cost, 10.0, 0.0)
    assert f"J = {text}  " in plain
    assert f"J {text}  " in format_progress(1.0, 1000.0, 1000.0, 2.0, cost, 10.0, 0.0, width=120)
