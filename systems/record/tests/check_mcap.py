#!/usr/bin/env python3
"""Independent check of a dynaplan MCAP log with the Python `mcap` package (+ `jsonschema`).

    check_mcap.py full    LOG EXPECT.json   # a complete log, read through its summary/index
    check_mcap.py partial LOG EXPECT.json   # a cut log, streamed up to the cut

EXPECT.json (written by tests/mcap_python_reader.rs from the Rust reader's counts):
    {"messages": N, "chunks": N, "episodes": [i, ...],
     "channels": {"/topic": {"schema": "foxglove.Log", "messages": N}, ...}}

Checks: schema names and encodings, channel topics and per-channel message counts, the finished
episodes on /episodes, every message against its embedded JSON Schema, every chunk is zstd and
decodes to its recorded size and CRC, images are base64 PNG. Prints one line per failure and a
closing "N passed, M failed" line; exits non-zero on any failure.
"""

import base64
import io
import json
import os
import sys
import zlib

import jsonschema
import zstandard
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

FOXGLOVE = {
    "foxglove.FrameTransforms",
    "foxglove.SceneUpdate",
    "foxglove.CompressedImage",
    "foxglove.Log",
}
OWN = {
    "dynaplan.Step",
    "dynaplan.Context",
    "dynaplan.AgentExchange",
    "dynaplan.Guard",
    "dynaplan.Perturbation",
    "dynaplan.Episode",
    "dynaplan.EpisodeStart",
    "dynaplan.RedExchange",
    "dynaplan.GuardExchange",
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

passed = 0
failures = []


def check(ok, what):
    global passed
    if ok:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what)


def decode_chunk(chunk):
    """Decompress a chunk ourselves (not through mcap) and verify size and CRC."""
    check(chunk.compression == "zstd", f"chunk compression {chunk.compression!r} is zstd")
    data = zstandard.ZstdDecompressor().decompress(
        chunk.data, max_output_size=chunk.uncompressed_size
    )
    check(len(data) == chunk.uncompressed_size, "chunk decodes to its uncompressed size")
    if chunk.uncompressed_crc != 0:
        check(zlib.crc32(data) == chunk.uncompressed_crc, "chunk CRC matches")
    return data


class Collector:
    def __init__(self):
        self.schemas = {}
        self.channels = {}
        self.validators = {}
        self.counts = {}
        self.messages = 0
        self.invalid = 0
        self.episodes = []
        self.metadata = {}
        self.chunks = 0

    def schema(self, s):
        self.schemas[s.id] = s

    def channel(self, c):
        self.channels[c.id] = c

    def validator(self, schema_id):
        v = self.validators.get(schema_id)
        if v is None:
            doc = json.loads(self.schemas[schema_id].data)
            cls = jsonschema.validators.validator_for(doc)
            cls.check_schema(doc)
            v = cls(doc)
            self.validators[schema_id] = v
        return v

    def message(self, m):
        ch = self.channels[m.channel_id]
        self.messages += 1
        self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1
        doc = json.loads(m.data)
        errors = list(self.validator(ch.schema_id).iter_errors(doc))
        if errors:
            self.invalid += 1
            if self.invalid <= 5:
                print(f"FAIL: {ch.topic} message at {m.log_time}: {errors[0].message}")
        name = self.schemas[ch.schema_id].name
        if name == "foxglove.CompressedImage":
            raw = base64.b64decode(doc["data"], validate=True)
            check(raw.startswith(PNG_MAGIC), f"{ch.topic}: image data is a base64 PNG")
        if name == "dynaplan.Episode":
            self.episodes.append(doc["episode"])
            check(doc["trajectory"]["episode"] == doc["episode"], "summary holds its episode")
        if ch.topic.startswith("/ep/"):
            ep = int(ch.topic.split("/")[2])
            check(ch.metadata.get("episode") == str(ep), f"{ch.topic}: episode metadata")
            ts = doc.get("timestamp")
            if ts is not None:
                check(
                    ts["sec"] * 10**9 + ts["nsec"] == m.log_time,
                    f"{ch.topic}: timestamp equals log time",
                )


def common_checks(c, expect):
    names = {s.name for s in c.schemas.values()}
    check(names <= FOXGLOVE | OWN, f"schema names {sorted(names - FOXGLOVE - OWN)} are known")
    check(
        all(s.encoding == "jsonschema" for s in c.schemas.values()),
        "every schema is jsonschema",
    )
    check(
        all(ch.message_encoding == "json" for ch in c.channels.values()),
        "every channel is json",
    )
    want = expect["channels"]
    topics = {ch.topic: ch for ch in c.channels.values()}
    check(
        sorted(topics) == sorted(want),
        f"channel topics: missing {sorted(set(want) - set(topics))}, "
        f"extra {sorted(set(topics) - set(want))}",
    )
    for t, w in want.items():
        ch = topics.get(t)
        if ch is None:
            continue
        check(
            c.schemas[ch.schema_id].name == w["schema"],
            f"{t}: schema {c.schemas[ch.schema_id].name} == {w['schema']}",
        )
        check(
            c.counts.get(t, 0) == w["messages"],
            f"{t}: {c.counts.get(t, 0)} messages == {w['messages']}",
        )
    check(c.messages == expect["messages"], f"{c.messages} messages == {expect['messages']}")
    check(c.invalid == 0, f"{c.invalid} messages fail their JSON Schema")
    check(
        sorted(c.episodes) == sorted(expect["episodes"]),
        f"finished episodes {sorted(c.episodes)} == {expect['episodes']}",
    )
    check(len(c.episodes) == len(set(c.episodes)), "one summary per episode")
    check("dynaplan.run" in c.metadata, "run metadata present")
    if "dynaplan.run" in c.metadata:
        json.loads(c.metadata["dynaplan.run"]["json"])


def full(path, expect):
    c = Collector()
    # 1. The indexed path a viewer takes: summary, chunk indexes, seeking reads.
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        check(summary is not None, "summary section present")
        check(len(summary.chunk_indexes) > 0, "chunk indexes present")
        check(
            all(ci.compression == "zstd" for ci in summary.chunk_indexes),
            "every chunk index says zstd",
        )
        for s in summary.schemas.values():
            c.schema(s)
        for ch in summary.channels.values():
            c.channel(ch)
        for m in reader.iter_metadata():
            c.metadata[m.name] = m.metadata
        for _schema, _channel, m in reader.iter_messages(log_time_order=True):
            c.message(m)
        stats = summary.statistics
        check(stats.message_count == c.messages, "statistics message count matches")
        check(stats.chunk_count == expect["chunks"], f"{stats.chunk_count} chunks == {expect['chunks']}")
        for cid, n in stats.channel_message_counts.items():
            check(c.counts.get(c.channels[cid].topic, 0) == n, "statistics per-channel count")
    common_checks(c, expect)
    # 2. A linear pass with our own zstd decoding and the data-section CRC.
    chunks = 0
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(r, Chunk):
                chunks += 1
                decode_chunk(r)
    check(chunks == expect["chunks"], f"linear pass: {chunks} chunks == {expect['chunks']}")


def partial(path, expect):
    """Stream the data section like a reader of a crashed run would: stop at the first
    incomplete record; use only chunks that arrived whole."""
    c = Collector()
    size = os.path.getsize(path)
    stopped = None
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True, record_size_limit=size).records
        while True:
            try:
                r = next(records)
            except StopIteration:
                break
            except Exception as e:  # the cut: EndOfFile, a length past the end, ...
                stopped = f"{type(e).__name__}: {e}"
                break
            if isinstance(r, Chunk):
                try:
                    decode_chunk(r)
                    inner = breakup_chunk(r, validate_crc=True)
                except Exception as e:
                    stopped = f"bad chunk: {e}"
                    break
                c.chunks += 1
                for x in inner:
                    if isinstance(x, Schema):
                        c.schema(x)
                    elif isinstance(x, Channel):
                        c.channel(x)
                    elif isinstance(x, Message):
                        c.message(x)
            elif isinstance(r, Metadata):
                c.metadata[r.name] = r.metadata
            elif isinstance(r, (DataEnd, Footer)):
                break
    check(stopped is not None, f"the cut log ends early ({stopped})")
    check(c.chunks == expect["chunks"], f"{c.chunks} complete chunks == {expect['chunks']}")
    common_checks(c, expect)


def main():
    mode, path, expect_path = sys.argv[1:4]
    with open(expect_path) as f:
        expect = json.load(f)
    {"full": full, "partial": partial}[mode](path, expect)
    print(f"check_mcap {mode}: {passed} passed, {len(failures)} failed")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
