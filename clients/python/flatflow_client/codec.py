"""CDR codec of the flatflow messages, built at run time from ``schemas/*.msg``.

Every ``schemas/<Type>.msg`` is registered as the ROS 2 type ``flatflow_msgs/msg/<Type>``
(the names the Rust side gives them: ``Message::TYPE_NAME`` in ``crates/msgs/src/lib.rs``,
and the bags' schema names). References such as ``flatflow_msgs/SeqStamp header`` are
resolved by rosbags' ``.msg`` parser to ``flatflow_msgs/msg/SeqStamp``. No field list is
copied here: change a schema and the codec follows.

Wire format, as ``crates/msgs/src/codec.rs`` writes it: the 4-byte encapsulation header
``00 01 00 00`` (plain CDR, little endian), then the fields in schema order, each primitive
aligned to its own size (1, 2, 4 or 8 bytes) counted from the first byte after the header,
fixed arrays as their elements back to back (no length), nested messages inline, no padding
after the last field. Every flatflow message is fixed-size. :func:`Codec.decode` applies the
Rust decoder's rules: exactly that header, a body that decodes, at most 7 trailing bytes and
all of them zero, every float64 finite. Whatever breaks a rule raises :class:`MsgError`,
never another exception.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

#: Encapsulation header of plain little-endian CDR (``CDR_LE``).
CDR_LE_HEADER = bytes([0x00, 0x01, 0x00, 0x00])
#: Package of every flatflow type.
PACKAGE = "flatflow_msgs"

_NUMPY = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


class MsgError(ValueError):
    """Bytes that are not a valid message of the expected type."""


def type_name(short: str) -> str:
    """``Clock`` -> ``flatflow_msgs/msg/Clock``."""
    return f"{PACKAGE}/msg/{short}"


def find_schemas(explicit: str | os.PathLike[str] | None = None) -> Path:
    """The ``schemas/`` directory: ``explicit``, else ``$FLATFLOW_SCHEMAS``, else the first
    ``schemas/`` holding ``SeqStamp.msg`` above this package (an editable install of the
    checkout, what scripts/python_env makes) or above the working directory."""
    tried = []
    for given in (explicit, os.environ.get("FLATFLOW_SCHEMAS")):
        if given:
            p = Path(given)
            if (p / "SeqStamp.msg").is_file():
                return p
            tried.append(str(p))
    for start in (Path(__file__).resolve().parent, Path.cwd().resolve()):
        for d in (start, *start.parents):
            p = d / "schemas"
            if (p / "SeqStamp.msg").is_file():
                return p
            tried.append(str(p))
    raise FileNotFoundError(
        "no flatflow schemas/ directory (with SeqStamp.msg) found; pass --schemas DIR or set "
        f"FLATFLOW_SCHEMAS (tried: {', '.join(dict.fromkeys(tried))})"
    )


class Codec:
    """The flatflow message types of one ``schemas/`` directory, and their CDR."""

    def __init__(self, schemas: str | os.PathLike[str] | None = None) -> None:
        self.schemas = find_schemas(schemas)
        self.store = get_typestore(Stores.EMPTY)
        defs: dict[str, Any] = {}
        for f in sorted(self.schemas.glob("*.msg")):
            defs.update(get_types_from_msg(f.read_text(encoding="utf-8"), type_name(f.stem)))
        if not defs:
            raise FileNotFoundError(f"no .msg files in {self.schemas}")
        self.store.register(defs)
        #: Short names (``Clock``, ...) of every type of the directory.
        self.names = sorted(n.rsplit("/", 1)[1] for n in defs)
        self._size = {n: len(self.encode(self.make(n))) for n in self.names}

    # ---- building ------------------------------------------------------------------------

    def _fields(self, name: str) -> list[tuple[str, tuple[Any, Any]]]:
        return self.store.fielddefs[self._full(name)][1]

    def _full(self, name: str) -> str:
        full = name if "/" in name else type_name(name)
        if full not in self.store.fielddefs:
            raise KeyError(f"unknown message type {name!r} (schemas in {self.schemas})")
        return full

    def _zero(self, desc: tuple[Any, Any]) -> Any:
        kind, detail = desc
        if kind == Nodetype.BASE:
            base = detail[0]
            if base == "string":
                return ""
            return 0.0 if base.startswith("float") else (False if base == "bool" else 0)
        if kind == Nodetype.NAME:
            return self.make(detail)
        if kind == Nodetype.ARRAY:
            inner, n = detail
            if inner[0] == Nodetype.BASE and inner[1][0] in _NUMPY:
                return np.zeros(n, dtype=_NUMPY[inner[1][0]])
            return [self._zero(inner) for _ in range(n)]
        if kind == Nodetype.SEQUENCE:
            inner = detail[0]
            if inner[0] == Nodetype.BASE and inner[1][0] in _NUMPY:
                return np.zeros(0, dtype=_NUMPY[inner[1][0]])
            return []
        raise TypeError(f"unsupported field {desc!r}")

    def make(self, name: str, **values: Any) -> Any:
        """A message of type ``name`` (``Clock`` or ``flatflow_msgs/msg/Clock``): every field
        zero (nested messages too), then ``values``; lists become arrays of the field's
        element type; a ``str`` given for a ``uint8[N]`` field is stored NUL-padded."""
        full = self._full(name)
        fields = dict(self._fields(full))
        unknown = set(values) - set(fields)
        if unknown:
            raise KeyError(f"{full} has no field {sorted(unknown)}")
        kwargs = {}
        for fname, desc in fields.items():
            if fname not in values:
                kwargs[fname] = self._zero(desc)
                continue
            v = values[fname]
            kind, detail = desc
            if kind == Nodetype.ARRAY and detail[0][0] == Nodetype.BASE:
                dtype = _NUMPY[detail[0][1][0]]
                if isinstance(v, str):
                    v = list(fixed_name(v, detail[1]))
                arr = np.array(v, dtype=dtype)
                if arr.shape != (detail[1],):
                    raise ValueError(f"{full}.{fname}: {detail[1]} elements, got {arr.shape}")
                v = arr
            kwargs[fname] = v
        return self.store.types[full](**kwargs)

    # ---- bytes ---------------------------------------------------------------------------

    def encode(self, msg: Any) -> bytes:
        """The CDR_LE bytes of ``msg`` (header included): what the Rust side sends."""
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__, little_endian=True))

    def size(self, name: str) -> int:
        """Encoded size of every message of type ``name`` (all flatflow types are fixed-size)."""
        return self._size[self._full(name).rsplit("/", 1)[1]]

    def decode(self, raw: bytes | bytearray | memoryview, name: str) -> Any:
        """The message of type ``name`` in ``raw``, checked like the Rust decoder
        (``flatflow_msgs::decode``); :class:`MsgError` otherwise."""
        full = self._full(name)
        raw = bytes(raw)
        if raw[:4] != CDR_LE_HEADER:
            raise MsgError(
                f"bad CDR encapsulation header {raw[:4].hex(' ')} (expected 00 01 00 00)"
            )
        size = self.size(full)
        if len(raw) < size:
            raise MsgError(f"malformed {full} payload: {len(raw)} bytes, expected {size}")
        extra = raw[size:]
        if len(extra) > 7 or any(extra):
            raise MsgError(f"{full} payload has {len(extra)} trailing bytes")
        try:
            msg = self.store.deserialize_cdr(raw[:size], full)
        except Exception as e:  # rosbags raises several kinds; all mean the same here
            raise MsgError(f"malformed {full} payload: {e}") from e
        for index, value in enumerate(self.floats(msg)):
            if not math.isfinite(value):
                raise MsgError(f"{full} contains a non-finite value ({value}) at float #{index}")
        return msg

    def floats(self, msg: Any) -> Iterator[float]:
        """Every float of ``msg`` in field order (what the finiteness check looks at)."""
        for fname, (kind, detail) in self._fields(msg.__msgtype__):
            v = getattr(msg, fname)
            if kind == Nodetype.BASE and detail[0].startswith("float"):
                yield float(v)
            elif kind == Nodetype.NAME:
                yield from self.floats(v)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                inner = detail[0]
                if inner[0] == Nodetype.BASE and inner[1][0].startswith("float"):
                    yield from (float(x) for x in v)
                elif inner[0] == Nodetype.NAME:
                    for item in v:
                        yield from self.floats(item)

    # ---- reading -------------------------------------------------------------------------

    def to_plain(self, msg: Any) -> dict[str, Any]:
        """``msg`` as plain Python values (dicts, lists, ints, floats), field names as in
        the schema: what ``flatflow topic echo --json`` prints for it."""
        out: dict[str, Any] = {}
        for fname, (kind, detail) in self._fields(msg.__msgtype__):
            v = getattr(msg, fname)
            if kind == Nodetype.NAME:
                out[fname] = self.to_plain(v)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
                out[fname] = [self.to_plain(x) for x in v]
            elif isinstance(v, np.ndarray):
                out[fname] = v.tolist()
            elif isinstance(v, np.generic):
                out[fname] = v.item()
            else:
                out[fname] = v
        return out


def fixed_name(s: str, n: int) -> bytes:
    """NUL-padded ASCII copy of ``s``, cut at ``n`` bytes (``fixed_name`` in system.rs)."""
    return s.encode("utf-8")[:n].ljust(n, b"\0")


def name_str(b: Any) -> str:
    """The text of a NUL-padded name (invalid UTF-8 gives ``""``, as in system.rs)."""
    raw = bytes(bytearray(int(x) for x in b))
    raw = raw.split(b"\0", 1)[0]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return ""
