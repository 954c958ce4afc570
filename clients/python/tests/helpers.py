"""What the tests share: the checkout, the bags to read, and FLATFLOW_NO_SKIP (set by
tests/python_client.rs), which turns a test that lacks its input into a failure."""

from __future__ import annotations

import os
import unittest
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[3]
FIXTURE_BAG = CHECKOUT / "bags" / "fixtures" / "tiny.mcap"


def need(value: str | None, what: str) -> str:
    """``value``, or a skip (a failure under FLATFLOW_NO_SKIP=1) saying ``what`` is missing."""
    if value:
        return value
    if os.environ.get("FLATFLOW_NO_SKIP") == "1":
        raise AssertionError(f"FLATFLOW_NO_SKIP=1 but {what} is not set")
    raise unittest.SkipTest(f"{what} is not set")


def flight_bags() -> list[Path]:
    """The bags of $FLATFLOW_BAGS (os.pathsep-separated): lock-step flights of the Rust
    services, given by tests/python_client.rs."""
    v = need(os.environ.get("FLATFLOW_BAGS"), "FLATFLOW_BAGS (bags of real flights)")
    return [Path(p) for p in v.split(os.pathsep) if p]


def messages(bag: Path):
    """(topic, schema name, schema text, log time, bytes) of every message of ``bag``."""
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        for schema, channel, m in make_reader(f).iter_messages(log_time_order=False):
            yield channel.topic, schema.name, schema.data.decode(), m.log_time, bytes(m.data)


def metadata(bag: Path, name: str = "flatflow") -> dict[str, str]:
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == name:
                return dict(m.metadata)
    return {}
