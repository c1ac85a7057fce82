"""The private rclpy and mcap API the package uses, each from one module behind a version guard
(ros/executor.py for rclpy, io/bag/writer.py for mcap): these tests fail loudly, naming what
changed, as soon as a new rclpy or mcap release moves any of it, and show that nothing else
in the package reaches for it."""

import os
import re

from tests.paths import ROOT

PACKAGE = os.path.join(ROOT, "deadzone_es_ros")


def _sources():
    for folder, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                yield os.path.relpath(path, ROOT), open(path, encoding="utf-8").read()


def test_rclpys_private_api_is_all_where_the_executor_module_expects_it():
    from deadzone_es_ros.ros.executor import private_api_problems

    assert private_api_problems() == [], "rclpy changed: " + "; ".join(private_api_problems())


def test_mcaps_private_chunk_closing_is_where_the_bag_writer_expects_it():
    from deadzone_es_ros.io.bag.writer import mcap_private_problems

    assert mcap_private_problems() == [], "mcap changed: " + "; ".join(mcap_private_problems())


def test_the_bag_writer_closes_its_chunk_with_the_guarded_method(tmp_path):
    from deadzone_es_ros.io.bag import BagWriter

    writer = BagWriter(tmp_path / "bag")
    assert writer._finalize_chunk is not None
    writer.close()


def test_private_rclpy_and_mcap_api_is_used_in_one_module_each():
    rclpy_private = re.compile(r"rclpy\._rclpy_pybind11|_parameter_overrides|rclpy_implementation|"
                               r"\.handle\.take_message")
    mcap_private = re.compile(r"_Writer__")
    found = {"rclpy": set(), "mcap": set()}
    for path, text in _sources():
        if rclpy_private.search(text):
            found["rclpy"].add(path)
        if mcap_private.search(text):
            found["mcap"].add(path)
    assert found == {"rclpy": {os.path.join("deadzone_es_ros", "ros", "executor.py")},
                     "mcap": {os.path.join("deadzone_es_ros", "io", "bag", "writer.py")}}


def test_take_queued_takes_nothing_on_an_rclpy_it_does_not_know(monkeypatch):
    from deadzone_es_ros.ros import executor

    monkeypatch.setattr(executor, "_SUPPORTED", False)
    assert executor.take_queued(object()) == 0 and not executor.can_take()


def test_a_writer_on_an_unknown_mcap_has_no_chunk_closer(monkeypatch):
    from deadzone_es_ros.io.bag import writer

    monkeypatch.setattr(writer, "mcap_version", lambda: "2.0.0")
    assert writer.chunk_closer(object()) is None
    assert writer.mcap_private_problems()[0] == "mcap 2.0.0 is not one of ('1.',)"
