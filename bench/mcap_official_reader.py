"""Opens tscal recordings with the official MCAP reader (the `mcap` package from PyPI, by
Foxglove): the summary and footer read, every chunk's CRC checked, every message decoded as
JSON. Prints one line per file and exits 1 if any file fails.

Usage: python mcap_official_reader.py RUN.mcap [RUN.mcap ...]
"""

import json
import sys

from mcap.reader import make_reader


def check(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary section (the file is not finished)")
        counts = {}
        for schema, channel, message in reader.iter_messages():
            json.loads(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        metadata = [m.name for m in reader.iter_metadata()]
    return {
        "chunks": len(summary.chunk_indexes),
        "messages": sum(counts.values()),
        "positions": counts.get("/position", 0),
        "metadata": metadata,
        "statistics_messages": summary.statistics.message_count if summary.statistics else None,
    }


def main(paths):
    failed = 0
    for path in paths:
        try:
            result = check(path)
            print(f"{path}: ok {json.dumps(result)}")
        except Exception as e:  # every failure of the reader is a finding, reported per file
            failed += 1
            print(f"{path}: FAILED {type(e).__name__}: {e}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
