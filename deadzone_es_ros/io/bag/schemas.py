"""MCAP schemas of ROS 2 message types: ``ros2msg`` definition text and RIHS01 type hashes.

Both come from the pinned ``rosbags`` library's ROS 2 Jazzy typestore, not from the
installed interface packages: a bag can be written (and tests run) where no ROS interface
package is installed.

* :func:`message_definition` — the type's fields followed by every nested type's fields
  (``====…`` line, ``MSG: pkg/Type``), rosbag2's concatenated form. rosbags regenerates the
  text from the parsed definition, so the comments and blank lines of the ``.msg`` files are
  not in it (the fields, their order and the nesting are the same; decoders ignore comments).
* :func:`type_description_hash` — the RIHS01 hash of the type description (REP 2011), as
  ``rosidl`` puts it into ``share/<pkg>/msg/<Type>.json`` and rmw reports it on discovery.
"""

from __future__ import annotations

import re
from functools import lru_cache

from .errors import BagError

_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


@lru_cache(maxsize=1)
def typestore():
    """The rosbags typestore of ROS 2 Jazzy (built once per process)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def normalize_type(type_name: str) -> str:
    """``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``; BagError on anything else."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f"message type '{type_name}' is not of the form pkg/msg/Type")
    return f"{match.group(1)}/{match.group(2) or 'msg'}/{match.group(3)}"


def _known(type_name: str) -> str:
    name = normalize_type(type_name)
    if name not in typestore().fielddefs:
        raise BagError(f"message type '{type_name}' is not in the ROS 2 Jazzy typestore of rosbags; "
                       "no schema can be written for it")
    return name


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type, nested definitions appended as rosbag2 does."""
    text, _md5 = typestore().generate_msgdef(_known(type_name), ros_version=2)
    return text


def type_description_hash(type_name: str) -> str:
    """RIHS01 hash (``RIHS01_<sha256>``) of a type's description."""
    return typestore().hash_rihs01(_known(type_name))


__all__ = ["typestore", "normalize_type", "message_definition", "type_description_hash"]
