"""Output paths that are not regular files (issue 21.4): a symlink is written through (the link
stays), a device or a fifo is written in place; nothing is ever renamed over them, so the file
system never changes. A full device (/dev/full) is one line and exit 1, for a file output and
for standard output. The CLI runs in-process (main(argv)): the process boundary is not tested."""

import json
import os
import stat
import threading

import pytest

from deadzone_es_ros.cli import main
from deadzone_es_ros.io.atomic_file import replaced_atomically

from .paths import ROOT

FIXTURE = f"{ROOT}/tests/fixtures/bag_v0_1_0"
SIMULATE = ("simulate", "--t-end", "2")


def _run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def _one_line(err, *words):
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, err


def _is_char_device(path):
    return stat.S_ISCHR(os.lstat(path).st_mode)


# -- the atomic write itself ----------------------------------------------------------------------------

def test_a_symlink_is_written_through_and_stays_a_symlink(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old\n")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    with replaced_atomically(str(link)) as tmp, open(tmp, "w") as handle:
        handle.write("new\n")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "made.json")
    with replaced_atomically(str(link)) as tmp, open(tmp, "w") as handle:
        handle.write("x")
    assert link.is_symlink() and (tmp_path / "made.json").read_text() == "x"


def test_a_fifo_is_written_in_place_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()))
    reader.start()
    with replaced_atomically(str(fifo)) as tmp, open(tmp, "w") as handle:
        handle.write("through the pipe\n")
    reader.join(timeout=30)
    assert got == ["through the pipe\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_dev_null_is_written_in_place_and_a_full_device_fails_the_write():
    with replaced_atomically("/dev/null") as tmp, open(tmp, "w") as handle:
        handle.write("gone")
    assert _is_char_device("/dev/null")
    with pytest.raises(OSError) as failed:
        with replaced_atomically("/dev/full") as tmp, open(tmp, "w") as handle:
            handle.write("x")
    assert failed.value.strerror == "No space left on device" and _is_char_device("/dev/full")


def test_a_name_without_extension_gets_a_temporary_without_one(tmp_path):
    """matplotlib takes the format from the temporary's name: ``plot --out run`` said
    "Format 'partial-2397' is not supported"."""
    with replaced_atomically(str(tmp_path / "run")) as tmp:
        assert os.path.splitext(os.path.basename(tmp))[1] == ""
        open(tmp, "w").close()
    assert (tmp_path / "run").is_file()


# -- the verbs --------------------------------------------------------------------------------------------

def test_simulate_json_to_dev_null_succeeds_and_dev_null_stays_a_device(capsys):
    status, out, err = _run(capsys, *SIMULATE, "--json", "/dev/null")
    assert status == 0 and json.loads(out)["steps"] == 200, err
    assert _is_char_device("/dev/null")


@pytest.mark.parametrize("argv", [
    (*SIMULATE, "--json", "/dev/full"),
    ("summarize", FIXTURE, "--json", "/dev/full"),
    ("plot", FIXTURE, "--out", "/dev/full"),
])
def test_a_full_device_is_one_line_and_exit_1(capsys, argv):
    status, out, err = _run(capsys, *argv)
    assert status == 1, err
    _one_line(err, "cannot write", "/dev/full", "No space left on device")
    assert _is_char_device("/dev/full")


@pytest.mark.parametrize("argv", [("params",), SIMULATE, ("summarize", FIXTURE)])
def test_standard_output_on_a_full_device_is_one_line_and_exit_1(capsys, monkeypatch, argv):
    with open("/dev/full", "w") as full:
        monkeypatch.setattr("sys.stdout", full)
        status = main(list(argv))
        _, err = capsys.readouterr()
    assert status == 1, err
    _one_line(err, "cannot write the output", "No space left on device")


def test_summarize_json_through_a_symlink_writes_its_target(capsys, tmp_path):
    target = tmp_path / "kept" / "summary.json"
    target.parent.mkdir()
    link = tmp_path / "s.json"
    link.symlink_to(target)
    status, out, err = _run(capsys, "summarize", FIXTURE, "--json", link)
    assert status == 0, err
    assert link.is_symlink() and json.loads(target.read_text()) == json.loads(out)


def test_simulate_out_through_a_symlinked_directory_and_file(capsys, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    elsewhere = tmp_path / "elsewhere.csv"
    (real / "series.csv").symlink_to(elsewhere)
    (tmp_path / "out").symlink_to(real)
    status, out, err = _run(capsys, *SIMULATE, "--out", tmp_path / "out")
    assert status == 0, err
    assert (tmp_path / "out").is_symlink() and (real / "series.csv").is_symlink()
    assert elsewhere.read_text().startswith("t,theta,u")
    assert (real / "run.png").is_file() and (real / "summary.json").is_file()


def test_plot_out_to_a_fifo_writes_the_png_through_it(capsys, tmp_path):
    fifo = tmp_path / "run.png"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, "rb").read()), daemon=True)
    reader.start()
    status, out, err = _run(capsys, "plot", FIXTURE, "--out", fifo)
    if status != 0:
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))      # release the reader
    reader.join(timeout=60)
    assert status == 0, err
    assert got and got[0].startswith(b"\x89PNG") and stat.S_ISFIFO(os.lstat(fifo).st_mode)
