#!/usr/bin/env python3
"""What a recording's messages compress to, per plant tick: as recorded (JSON) and with
their numbers re-encoded as raw little-endian binary (every field, no names), in chunks
of a flush, at zstd levels 1 and 3. Numbers in docs/BENCHMARKS.md ("Replay's memory, and
the recording's size and CPU"). It reads a recording with JSON payloads, as tandem wrote
them before CDR (docs/foxglove.md).

    pip install mcap zstandard
    tools/bench/recompress.py RUN_DIR/run.mcap
"""
import json
import struct
import sys

import zstandard
from mcap.reader import make_reader

CHUNK = 410  # messages: about one flush (50 ticks) of the cooperative mission at 1 kHz
NOT_PAYLOADS = ("/tf", "/scene", "/events", "/plant/timing")


def numbers(x, out):
    if isinstance(x, dict):
        for v in x.values():
            numbers(v, out)
    elif isinstance(x, list):
        for v in x:
            numbers(v, out)
    elif isinstance(x, bool):
        out.append(struct.pack("<B", x))
    elif isinstance(x, int):
        out.append(struct.pack("<Q", x & (2**64 - 1)))
    elif isinstance(x, float):
        out.append(struct.pack("<d", x))


def main(path):
    as_json, as_binary, ticks = [], [], 0
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages():
            as_json.append(m.data)
            ticks += channel.topic == "/plant/state"
            if channel.topic in NOT_PAYLOADS:
                as_binary.append(m.data)
                continue
            out = []
            numbers(json.loads(m.data), out)
            as_binary.append(b"".join(out))
    for name, msgs in (("json", as_json), ("binary", as_binary)):
        for level in (1, 3):
            z = zstandard.ZstdCompressor(level=level)
            total = sum(
                len(z.compress(b"".join(msgs[i : i + CHUNK])))
                for i in range(0, len(msgs), CHUNK)
            )
            print(f"{name} level {level}: {total / ticks:.0f} B per plant tick")


if __name__ == "__main__":
    main(sys.argv[1])
