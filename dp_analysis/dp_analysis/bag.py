"""rosbag2 bags in MCAP storage: the topics we record, writing, repair and reading back.

No ROS graph is needed here: bags are written and read with ``rosbags``.
Each MCAP channel's schema embeds the full message definition (``ros2msg``,
dependencies included), so any MCAP tool decodes every message without
``dp_interfaces`` installed.
"""

from __future__ import annotations

import json
import shutil
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dp_graph import names

ROS_DISTRO = "jazzy"
CUSTOM_DATA_FILE = "custom_data.json"
BAG_VERSION = 9
#: The rosbags version whose MCAP writer ``BagWriter.write`` mirrors byte for byte (pyproject.toml pins it).
ROSBAGS_MCAP_VERSION = "0.11.9"
#: An MCAP Message record's opcode, length, and its channel id, sequence, log and publish times.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: rosbags closes a chunk once its uncompressed size passes this (McapWriter.write).
_CHUNK_BYTES = 2**20


def topics(namespace: str = "") -> dict[str, str]:
    """Every recorded topic of the graph, resolved in ``namespace``, with its type (the contract's list)."""
    return {names.resolve(t, namespace): msgtype for t, msgtype in names.TOPICS.items()}


#: The topics under no namespace: today's names (``/dp/...``, ``/clock``, ``/diagnostics``).
TOPICS = topics()
#: Topics that carry exactly one message per control step in a lock-step run
#: (``/dp/sim/odom`` and ``/clock`` carry one more: the final state).
PER_STEP_TOPICS = tuple(names.resolve(t) for t in names.PER_STEP_TOPICS)
PER_STATE_TOPICS = tuple(names.resolve(t) for t in names.PER_STATE_TOPICS)


class BagError(ValueError):
    """A path is not a readable bag, or lacks what an analysis needs."""


def _interface_dirs() -> list[Path]:
    """Where the installed dp_interfaces .msg files are: the ament index, then the installed package's prefix.

    ``share/dp_interfaces/msg`` under each prefix of ``AMENT_PREFIX_PATH`` (a
    colcon install space), then under the prefix the ``dp_interfaces`` Python
    package is installed in, then ``sys.prefix``. Never the source tree.
    """
    import importlib.util
    import os

    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    spec = importlib.util.find_spec("dp_interfaces")
    if spec is not None and spec.submodule_search_locations:
        # <prefix>/lib/pythonX.Y/site-packages/dp_interfaces
        prefixes.append(Path(list(spec.submodule_search_locations)[0]).resolve().parents[3])
    prefixes.append(Path(sys.prefix))
    return [p / "share" / "dp_interfaces" / "msg" for p in prefixes]


def typestore():
    """A Jazzy typestore with the dp_interfaces messages registered from their .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for directory in _interface_dirs():
        files = sorted(directory.glob("*.msg"))
        if files:
            types = {}
            for f in files:
                types.update(get_types_from_msg(f.read_text(), f"dp_interfaces/msg/{f.stem}"))
            store.register(types)
            return store
    raise BagError(
        "no dp_interfaces .msg files found (looked in "
        + ", ".join(map(str, _interface_dirs()))
        + "); is dp_interfaces installed, or its install space sourced?"
    )


class BagWriter:
    """A rosbag2 (version 9, MCAP) writer that keeps complete chunks on disk.

    The MCAP file is flushed every time a chunk is closed, so a recorder killed
    with SIGKILL leaves every complete chunk readable (``dp-replay --repair``).

    ``write`` is the recorder's per-message cost, so it does what rosbags'
    ``Writer.write`` and ``McapWriter.write`` do (uncompressed storage, no
    per-message compression) in one struct pack instead of five ``BytesIO``
    writes and two method calls: about 4x less CPU per message, and the same
    bytes on disk (test/test_bag_writer.py compares the files).
    ``fast=False`` writes through rosbags' own path.
    """

    def __init__(
        self,
        path: Path,
        topics: dict[str, str] | None = None,
        custom_data: dict[str, str] | None = None,
        fast: bool = True,
    ):
        self.path = Path(path)
        self.store = typestore()
        self.writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self.writer.set_custom_data(key, value)
        self.writer.open()
        if custom_data:
            # Beside the MCAP too, so that a repair after a crash can restore it.
            (self.path / CUSTOM_DATA_FILE).write_text(json.dumps(custom_data))
        self.connections = {}
        self.counts: dict[str, int] = {}
        self._chunks = 0
        storage = self.writer.storage
        # The mirror is exact only for uncompressed chunks and messages, as opened above.
        self.fast = fast and self.writer.compression_mode.name == "NONE" and storage.compression == ""
        for topic, msgtype in (topics or {}).items():
            self.add_topic(topic, msgtype)

    def add_topic(self, topic: str, msgtype: str):
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
            self.counts[topic] = 0
        return self.connections[topic]

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if not self.fast:
            self.writer.write(self.connections[topic], timestamp_ns, data)
            self.counts[topic] += 1
            storage = self.writer.storage
            if len(storage.chunks) != self._chunks:
                self._chunks = len(storage.chunks)
                storage.bio.flush()
            return
        cid = self.connections[topic].id
        t = timestamp_ns
        writer = self.writer
        storage = writer.storage
        chunk = storage.chunk
        # rosbags Writer.write's bookkeeping ...
        writer.counts[cid] += 1
        if t < writer.min_timestamp:
            writer.min_timestamp = t
        if t > writer.max_timestamp:
            writer.max_timestamp = t
        # ... and McapWriter.write's: summary statistics, the chunk's time range and message index.
        if t < storage.message_start_time:
            storage.message_start_time = t
        if t > storage.message_end_time:
            storage.message_end_time = t
        storage.channel_stats[cid] += 1
        if t < chunk.message_start_time:
            chunk.message_start_time = t
        if t > chunk.message_end_time:
            chunk.message_end_time = t
        bio = chunk.bio
        chunk.msgs[cid].append((t, bio.tell()))
        bio.write(_MESSAGE_HEAD.pack(0x05, 22 + len(data), cid, 0, t, t))
        bio.write(data)
        self.counts[topic] += 1
        if bio.tell() > _CHUNK_BYTES:
            storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        self.writer.close()
        set_distro(self.path)


def set_distro(path: Path) -> None:
    """rosbags writes ``ros_distro: rosbags``; these bags are Jazzy's."""
    meta_path = Path(path) / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    meta["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO
    tmp = meta_path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
    tmp.replace(meta_path)


# ---------------------------------------------------------------- checks and repair


def mcap_files(path: Path) -> list[Path]:
    return sorted(Path(path).glob("*.mcap"))


def check_bag(path: Path) -> None:
    """Raise BagError naming what is missing: the directory, ``metadata.yaml`` or an MCAP file."""
    path = Path(path)
    if not path.is_dir():
        raise BagError(
            f"{path} is not a bag: not a directory (a rosbag2 bag is a directory with metadata.yaml and *.mcap)"
        )
    missing = []
    if not (path / "metadata.yaml").is_file():
        missing.append("metadata.yaml")
    if not mcap_files(path):
        missing.append("an MCAP file (*.mcap)")
    if missing:
        hint = " (a recorder that was killed leaves no metadata.yaml: try --repair)" if mcap_files(path) else ""
        raise BagError(f"{path} is not a complete bag: missing {' and '.join(missing)}{hint}")


@dataclass
class RepairReport:
    messages: int
    per_topic: dict[str, int]
    truncated_bytes: int


def repair(path: Path) -> RepairReport:
    """Rebuild ``metadata.yaml`` and the MCAP summary and index from the complete chunks.

    Messages are read record by record up to the first incomplete one and
    written into a fresh bag, which then replaces the damaged one.
    """
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    path = Path(path)
    files = mcap_files(path)
    if not path.is_dir() or not files:
        raise BagError(f"{path}: nothing to repair, no MCAP file found")
    source = files[0]
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[int, int, bytes]] = []
    good_end = 0
    with source.open("rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, bytes(record.data)))
                good_end = f.tell()
        except Exception:  # noqa: BLE001 - a truncated record ends the readable part, whatever it raises
            pass
        size = f.seek(0, 2)
    tmp = path.with_name(path.name + ".repair")
    if tmp.exists():
        shutil.rmtree(tmp)
    writer = Writer(tmp, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    custom = path / CUSTOM_DATA_FILE
    custom_data = json.loads(custom.read_text()) if custom.is_file() else {}
    for key, value in custom_data.items():
        writer.set_custom_data(key, value)
    writer.open()
    if custom_data:
        (tmp / CUSTOM_DATA_FILE).write_text(json.dumps(custom_data))
    store = get_typestore(Stores.EMPTY)
    conns = {}
    for cid, channel in channels.items():
        schema = schemas[channel.schema_id]
        store.register(types_of_schema(schema))
        conns[cid] = writer.add_connection(channel.topic, schema.name, typestore=store)
    per_topic: dict[str, int] = {c.topic: 0 for c in channels.values()}
    for cid, t, data in messages:
        writer.write(conns[cid], t, data)
        per_topic[channels[cid].topic] += 1
    writer.close()
    set_distro(tmp)
    damaged = path.with_name(path.name + ".damaged")
    if damaged.exists():
        shutil.rmtree(damaged)
    path.rename(damaged)
    tmp.rename(path)
    (path / f"{tmp.name}.mcap").rename(path / f"{path.name}.mcap")
    meta_path = path / "metadata.yaml"
    meta_path.write_text(meta_path.read_text().replace(f"{tmp.name}.mcap", f"{path.name}.mcap"))
    shutil.rmtree(damaged)
    return RepairReport(len(messages), per_topic, max(0, size - good_end))


def types_of_schema(schema) -> dict:
    """Message types of a ``ros2msg`` schema: the main definition and its MSG: sections."""
    text = schema.data.decode()
    parts = text.split("=" * 80 + "\n")
    types = get_types_from_msg(parts[0], schema.name)
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        name = header.removeprefix("MSG: ").strip()
        if "/msg/" not in name:
            name = name.replace("/", "/msg/", 1)
        types.update(get_types_from_msg(body, name))
    return types
