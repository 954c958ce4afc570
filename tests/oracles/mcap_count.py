"""Counts the messages the reference Python MCAP library reads from a bag, record by record
from the start, stopping at a cut (what `mcap recover` keeps): the public-reader check of
the logger-kill drill (tests/docker/drills.rs)."""
import sys

from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader

count = 0
with open(sys.argv[1], "rb") as f:
    try:
        for record in StreamReader(f).records:
            if isinstance(record, Message):
                count += 1
    except (McapError, EOFError) as cut:
        print(f"stopped at the cut: {type(cut).__name__}: {cut}", file=sys.stderr)
print(count)
