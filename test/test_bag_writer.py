"""The recorder's fast ``BagWriter.write`` writes the same bag as rosbags' own writer, byte for byte.

No ROS graph: both paths get the same messages (several topics, enough to
close two chunks, timestamps out of order as several publishers give them),
and the files are compared whole; the bag is then read back by the readers
the project uses (rosbags' AnyReader, the mcap library).
"""

from __future__ import annotations

import random

import yaml

from dp_analysis.bag import ROSBAGS_MCAP_VERSION, TOPICS, BagWriter, repair


def _messages(n: int = 12000):
    rng = random.Random(7)
    topics = sorted(TOPICS)
    t = 1_700_000_000_000_000_000
    for i in range(n):
        t += rng.randrange(0, 2_000_000)
        jitter = rng.randrange(-500_000, 500_000)  # receive order is not stamp order
        size = rng.choice((8, 64, 200, 1200))
        yield topics[i % len(topics)], t + jitter, rng.randbytes(size)


def _write(path, fast: bool, messages):
    writer = BagWriter(path, TOPICS, custom_data={"dp_run": "{}"}, fast=fast)
    assert writer.fast is fast
    for topic, t, data in messages:
        writer.write(topic, t, data)
    counts = dict(writer.counts)
    writer.close()
    return counts


def test_fast_write_is_byte_identical_to_rosbags(tmp_path):
    from importlib.metadata import version

    assert version("rosbags") == ROSBAGS_MCAP_VERSION, "BagWriter.write mirrors this rosbags version's McapWriter"
    messages = list(_messages())
    # The same bag name: rosbags stores the file's relative path inside the MCAP too.
    fast_counts = _write(tmp_path / "fast" / "bag", True, messages)
    slow_counts = _write(tmp_path / "slow" / "bag", False, messages)
    assert fast_counts == slow_counts
    assert sum(fast_counts.values()) == len(messages)
    fast_mcap = (tmp_path / "fast" / "bag" / "bag.mcap").read_bytes()
    slow_mcap = (tmp_path / "slow" / "bag" / "bag.mcap").read_bytes()
    assert len(fast_mcap) > 2 * 2**20  # at least two chunks were closed
    assert fast_mcap == slow_mcap
    fast_meta = yaml.safe_load((tmp_path / "fast" / "bag" / "metadata.yaml").read_text())
    slow_meta = yaml.safe_load((tmp_path / "slow" / "bag" / "metadata.yaml").read_text())
    assert fast_meta == slow_meta


def test_fast_written_bag_reads_back(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    messages = list(_messages(3000))
    _write(tmp_path / "bag", True, messages)
    with AnyReader([tmp_path / "bag"], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        got = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    assert got == sorted(messages)
    with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == len(messages)
    # A recorder killed after the first chunks: repair keeps every complete one.
    report = repair(tmp_path / "bag")
    assert report.messages == len(messages)
