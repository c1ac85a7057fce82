"""io.bag on synthetic data (no ROS): rosbag2/MCAP layout, both third-party readers, truncation."""

import json
import os
import shutil
import sys

import numpy as np
import pytest
import yaml

from deadzone_es_ros.core.topology import DATA_QOS as TOPOLOGY_DATA_QOS
from deadzone_es_ros.core.simulation import simulate
from deadzone_es_ros.core.summary import run_summary
from deadzone_es_ros.core.topology import TOPICS
from deadzone_es_ros.io.bag import (GRAPH_TOPICS, RECORDING_METADATA_NAME, ROSBAG2_METADATA_NAME, BagError,
                                    BagReader, BagWriter, message_definition, read_float_series,
                                    run_metadata_for, type_description_hash)
from deadzone_es_ros.io.parameter_files import load_config, load_parameter_files
from deadzone_es_ros.io.recorded_run import load_recorded_run

from .cli import cli
from .paths import PHYSICAL, ROOT

GRAPH_TYPES = sorted({topic.type for topic in TOPICS})

rosbags_typesys = pytest.importorskip("rosbags.typesys")
TYPESTORE = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
TS_NS = 10_000_000


def cdr(type_name, **fields):
    cls = TYPESTORE.types[type_name]
    return TYPESTORE.serialize_cdr(cls(**fields), type_name)


def float64(value):
    return cdr("std_msgs/msg/Float64", data=float(value))


def clock(ns):
    time_cls = TYPESTORE.types["builtin_interfaces/msg/Time"]
    return cdr("rosgraph_msgs/msg/Clock", clock=time_cls(sec=ns // 10**9, nanosec=ns % 10**9))


def joint_state(ns, position):
    time_cls = TYPESTORE.types["builtin_interfaces/msg/Time"]
    header = TYPESTORE.types["std_msgs/msg/Header"](stamp=time_cls(sec=ns // 10**9, nanosec=ns % 10**9),
                                                    frame_id="")
    return cdr("sensor_msgs/msg/JointState", header=header, name=["theta", "phi", "u_applied"],
               position=np.asarray(position, dtype=float), velocity=np.zeros(0), effort=np.zeros(0))


def write_synthetic_bag(path, steps=50, run=None, chunk_size=64 * 1024):
    """/clock, /measurement, /theta for ``steps`` steps; returns the written (topic, log, publish, raw)."""
    written = []
    writer = BagWriter(path, chunk_size=chunk_size)
    if run is not None:
        writer.set_run_metadata(run)
    for topic in ("/clock", "/measurement", "/theta"):
        writer.add_topic(topic, GRAPH_TOPICS[topic])
    for k in range(steps):
        t = k * TS_NS
        for topic, data in (("/clock", clock(t)), ("/measurement", joint_state(t, [0.1 * k, -k, 2.5])),
                            ("/theta", float64(0.01 * k))):
            writer.write(topic, data, log_time_ns=t + 1000, publish_time_ns=t, sequence=k + 1)
            written.append((topic, t + 1000, t, data))
    writer.close()
    return written


def test_writer_output_reads_back_identically_with_mcap_ros2_rosbags_and_our_reader(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "synthetic"
    written = write_synthetic_bag(bag)
    mcap_file = bag / "synthetic_0.mcap"
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "synthetic_0.mcap"]

    ours = [(m.topic, m.log_time, m.publish_time, m.data) for m in BagReader(bag).messages()]
    assert ours == written

    with open(mcap_file, "rb") as handle:              # mcap + mcap_ros2's CDR decoder
        decoded = list(make_reader(handle, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert [(c.topic, m.log_time, m.publish_time) for _, c, m, _ in decoded] == [(w[0], w[1], w[2]) for w in written]
    thetas = [msg.data for _, c, _, msg in decoded if c.topic == "/theta"]
    assert thetas == [0.01 * k for k in range(50)]
    last_state = [msg for _, c, _, msg in decoded if c.topic == "/measurement"][-1]
    assert list(last_state.name) == ["theta", "phi", "u_applied"] and last_state.header.stamp.nanosec == 490_000_000

    for source in (bag, mcap_file):                      # directory (metadata.yaml) and bare .mcap
        with AnyReader([source], default_typestore=TYPESTORE) as reader:
            got = [(c.topic, t, raw) for c, t, raw in reader.messages()]
            assert got == [(w[0], w[1], w[3]) for w in written]
            theta_conn = next(c for c in reader.connections if c.topic == "/theta")
            assert reader.deserialize(got[-1][2], theta_conn.msgtype).data == pytest.approx(0.49)


def test_metadata_yaml_agrees_with_the_mcap_file(tmp_path):
    from mcap.reader import make_reader

    bag = tmp_path / "agree"
    write_synthetic_bag(bag, steps=30)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(bag / "agree_0.mcap", "rb") as handle:
        reader = make_reader(handle)
        header = reader.get_header()
        summary = reader.get_summary()
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    stats = summary.statistics
    assert header.profile == "ros2"
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["agree_0.mcap"] and info["files"][0]["path"] == "agree_0.mcap"
    assert info["message_count"] == stats.message_count == info["files"][0]["message_count"] == 90
    assert info["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time == 1000
    assert info["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time == 29 * TS_NS
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    channels = {c.topic: c for c in summary.channels.values()}
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        channel = channels[meta["name"]]
        assert entry["message_count"] == stats.channel_message_counts[channel.id] == 30
        assert meta["type"] == summary.schemas[channel.schema_id].name == GRAPH_TOPICS[meta["name"]]
        assert summary.schemas[channel.schema_id].encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == channel.metadata["topic_type_hash"]
        assert meta["type_description_hash"].startswith("RIHS01_")
        qos = meta["offered_qos_profiles"]       # v9: a list of QoS dicts, same as the channel's YAML
        assert qos == yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last" and qos[0]["depth"] == TOPOLOGY_DATA_QOS.depth
    serialized = yaml.safe_load(records[ROSBAG2_METADATA_NAME]["serialized_metadata"])
    assert serialized == info


def test_schema_text_concatenates_nested_definitions_as_rosbag2_does():
    text = message_definition("sensor_msgs/msg/JointState")
    sections = text.split("=" * 80 + "\n")
    assert "std_msgs/Header header" in sections[0] and "float64[] position" in sections[0]
    assert sections[1].startswith("MSG: std_msgs/Header\n") and "builtin_interfaces/Time stamp" in sections[1]
    assert sections[2].startswith("MSG: builtin_interfaces/Time\n") and "uint32 nanosec" in sections[2]
    assert len(sections) == 3
    assert message_definition("std_msgs/msg/Float64").strip().endswith("float64 data")


def test_type_hash_is_the_installed_type_description_hash():
    assert type_description_hash("std_msgs/msg/Float64") == \
        "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a"
    assert type_description_hash("rosgraph_msgs/msg/Clock").startswith("RIHS01_")


def installed_interface_file(type_name, suffix):
    """share/<pkg>/msg/<Type><suffix> of the interface packages installed with rclpy, or None."""
    package, kind, name = type_name.split("/")
    for prefix in (sys.prefix, *os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidate = os.path.join(prefix, "share", package, kind, name + suffix) if prefix else ""
        if candidate and os.path.isfile(candidate):
            return candidate
    return None


def msg_fields(text):
    """The field and constant lines of .msg text, comments and blank lines dropped."""
    lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
    return [line for line in lines if line]


@pytest.mark.parametrize("type_name", GRAPH_TYPES + ["std_msgs/msg/Header", "builtin_interfaces/msg/Time"])
def test_rosbags_schema_and_hash_agree_with_the_installed_interface_files(type_name):
    """rosbags' typestore gives the RIHS01 hash rosidl generated (share/<pkg>/msg/<Type>.json)
    and the fields of the installed .msg file (without its comments)."""
    description = installed_interface_file(type_name, ".json")
    if description is None:
        pytest.skip(f"{type_name}: no installed type description")
    with open(description, encoding="utf-8") as handle:
        hashes = {e["type_name"]: e["hash_string"] for e in json.load(handle)["type_hashes"]}
    assert type_description_hash(type_name) == hashes[type_name]
    with open(installed_interface_file(type_name, ".msg"), encoding="utf-8") as handle:
        installed = handle.read()
    own = message_definition(type_name).split("=" * 80 + "\n")[0]
    assert msg_fields(own) == msg_fields(installed)


def test_unknown_or_malformed_types_are_refused_with_a_bag_error(tmp_path):
    with pytest.raises(BagError, match="not of the form"):
        message_definition("Float64")
    with pytest.raises(BagError, match="typestore"):
        type_description_hash("no_such_pkg/msg/Thing")
    with BagWriter(tmp_path / "unknown") as writer:
        with pytest.raises(BagError, match="no_such_pkg/msg/Thing"):
            writer.add_topic("/thing", "no_such_pkg/msg/Thing")


@pytest.mark.parametrize("fraction", [0.97, 0.6, 0.3])
def test_truncated_file_yields_the_written_prefix_and_says_where_it_stops(tmp_path, fraction):
    bag = tmp_path / "cut"
    written = write_synthetic_bag(bag, steps=400, chunk_size=2048)
    (bag / "metadata.yaml").unlink()                      # as after a SIGKILL of the recorder
    mcap_file = bag / "cut_0.mcap"
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:int(len(data) * fraction)])
    reader = BagReader(bag)
    got = [(m.topic, m.log_time, m.publish_time, m.data) for m in reader.messages()]
    assert 0 < len(got) <= len(written)          # a cut in the summary section loses no message
    assert got == written[:len(got)]
    assert reader.truncation is not None and reader.truncation.messages == len(got)
    assert f"truncated after {len(got)} messages" in str(reader.truncation)
    assert len(got) >= fraction * len(written) - 3 * 60   # at most ~one 2 kB chunk lost beyond the cut


def test_flushed_prefix_of_an_unclosed_writer_is_readable(tmp_path):
    bag = tmp_path / "open"
    writer = BagWriter(bag, flush_period_s=3600.0)
    writer.add_topic("/theta", "std_msgs/msg/Float64")
    for k in range(100):
        writer.write("/theta", float64(k), k * TS_NS)
    writer.flush()
    for k in range(100, 110):                             # still in the open chunk
        writer.write("/theta", float64(k), k * TS_NS)
    snapshot = tmp_path / "snapshot"
    shutil.copytree(bag, snapshot)                        # what a SIGKILL now would leave
    writer.close()
    reader = BagReader(snapshot)
    values = read_float_series(reader, ["/theta"])["/theta"]
    assert values == [float(k) for k in range(100)]
    assert reader.truncation is not None and reader.truncation.messages == 100
    assert BagReader(bag).scan().truncation is None


def test_run_metadata_round_trips_and_existing_bag_is_refused(tmp_path):
    params = load_parameter_files([PHYSICAL])
    bag = tmp_path / "meta"
    write_synthetic_bag(bag, steps=3, run=run_metadata_for(params, "lockstep"))
    run = BagReader(bag).run_metadata()
    assert run["parameters"] == json.loads(json.dumps(params))
    assert run["mode"] == "lockstep" and run["model"] == "physical" and run["seed"] == 0
    assert run["package_version"] and run["git_revision"]
    assert BagReader(bag).metadata_record(RECORDING_METADATA_NAME) is None
    with pytest.raises(BagError, match="already exists"):
        BagWriter(bag)
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "nowhere")


def simulated_bag(path, t_end=30.0, es_start=10.0, cut_fraction=None):
    """A bag holding an offline simulation's series as the graph would publish them."""
    config = load_config([PHYSICAL], **{"simulation.t_end": t_end, "extremum_seeker.start_time": es_start})
    result = simulate(config)
    writer = BagWriter(path, chunk_size=4096)
    writer.set_run_metadata(run_metadata_for(dict(config.parameters), "lockstep"))
    names = {"/theta": "theta", "/u": "u", "/delta": "delta", "/delta_hat": "delta_hat", "/cost": "cost",
             "/gradient": "gradient"}
    for topic in names:
        writer.add_topic(topic, GRAPH_TOPICS[topic])
    for k in range(result.steps):
        for topic, name in names.items():
            writer.write(topic, float64(result[name][k]), k * TS_NS)
    writer.close()
    if cut_fraction is not None:
        mcap_file = path / f"{path.name}_0.mcap"
        data = mcap_file.read_bytes()
        mcap_file.write_bytes(data[:int(len(data) * cut_fraction)])
    return config, result


def test_summary_from_a_bag_equals_the_summary_of_the_series_it_holds(tmp_path):
    config, result = simulated_bag(tmp_path / "sim")
    expected = run_summary(result.signals, config, result.wall_time_s, result.stopped_reason)
    proc = cli("summarize", str(tmp_path / "sim"), "--json", str(tmp_path / "s.json"), cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    got = json.loads((tmp_path / "s.json").read_text())
    assert set(got) == set(expected)
    for key in expected:
        if key != "wall_time_s":
            assert got[key] == expected[key], key
    run = load_recorded_run(tmp_path / "sim")
    np.testing.assert_array_equal(run["delta_hat"], result["delta_hat"])
    assert run.config.parameters == config.parameters and run.steps == result.steps
    assert run.wall_time_s is None                   # no recorder reception report in this bag


def test_plot_of_a_truncated_bag_exits_nonzero_with_one_clear_line(tmp_path):
    simulated_bag(tmp_path / "cut", t_end=20.0, cut_fraction=0.5)
    png = tmp_path / "cut.png"
    proc = cli("plot", str(tmp_path / "cut"), "--out", str(png), cwd=ROOT)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert "truncated after" in proc.stderr and "readable" in proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"       # the readable prefix is still drawn

    proc = cli("plot", str(tmp_path / "missing"), cwd=ROOT)
    assert proc.returncode == 2 and "does not exist" in proc.stderr and "Traceback" not in proc.stderr

