"""A streaming ULog writer: the file format of PX4's logger, written with ``struct``.

ULog (PX4's log format, self-describing) is a 16-byte header followed by messages, each a
3-byte header (``uint16`` payload size, ``uint8`` type) and its payload, little endian:

- header: the magic ``ULog`` + ``0x01 0x12 0x35``, the version (1) and the start time (us);
- ``B`` flag bits, right after the header: 8 compatible and 8 incompatible flag bytes and
  three appended-data offsets, all zero here (no appended data);
- the definitions: ``F`` formats (``name:type field;type field;...``), ``I`` info (a typed
  key such as ``char[9] sys_name`` and its value), ``P`` initial parameters (``int32_t`` or
  ``float``);
- the data, which the first ``A`` subscription starts: ``A`` (multi id, message id, format
  name), ``D`` data (message id and the packed fields), ``L`` logged strings (level,
  timestamp, text), ``P`` parameter changes, ``S`` sync markers.

Every format's first field is ``uint64_t timestamp`` (us, the log's clock). Fields are
packed with no implicit alignment: a format can only hold explicit padding, in fields named
``_padding<N>``, and a data message may leave out the padding at its end; the formats of
:mod:`uam_fc.ulog.topics` need none, so their messages are the fields back to back.

Streamed, not held: each message goes straight to the binary file object the caller gives
(a buffered file), which :meth:`UlogWriter.tick` flushes once ``flush_period_us`` of the
caller's clock has passed (with a sync marker before it, so a reader that lost its place
in a damaged file can find the next message). A process killed between flushes leaves a
file that readers open up to its last flush, or further: a ULog reader stops at the first
message cut short. Memory is bounded: one packed ``struct`` per format, nothing kept per
message.
"""

from __future__ import annotations

import re
import struct
from typing import BinaryIO

__all__ = ["UlogWriter", "UlogFormat", "LOG_LEVELS", "SYNC_MAGIC"]

HEADER_MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
# Log levels of the ``L`` message, as the Linux kernel's, sent as the ASCII digit
LOG_LEVELS = {
    "emergency": ord("0"),
    "alert": ord("1"),
    "critical": ord("2"),
    "error": ord("3"),
    "warning": ord("4"),
    "notice": ord("5"),
    "info": ord("6"),
    "debug": ord("7"),
}
# ULog's C types: their struct code
_CODES = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "char": "c",
}
_TYPE_RE = re.compile(r"([a-z0-9_]+)(?:\[(\d+)\])?")
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_MAX_PAYLOAD = 0xFFFF
_FLAG_BITS = struct.pack("<HB", 40, ord("B")) + bytes(40)  # all flags and offsets zero


class UlogFormat:
    """One message format: its name, its fields (``(type, name)``, arrays as ``float[3]``)
    and the ``struct`` that packs a data message of it, header included. ``size``: the
    packed bytes of one sample (the fields); ``width``: how many values one sample takes
    (an array field takes its length)."""

    __slots__ = ("name", "fields", "size", "width", "text", "_payload")

    def __init__(self, name: str, fields) -> None:
        if not _NAME_RE.fullmatch(name):
            raise ValueError(f"bad format name {name!r}")
        fields = tuple((str(t), str(n)) for t, n in fields)
        if not fields or fields[0] != ("uint64_t", "timestamp"):
            raise ValueError(f"{name}: the first field must be 'uint64_t timestamp'")
        codes, width, names = [], 0, set()
        for t, n in fields:
            m = _TYPE_RE.fullmatch(t)
            if m is None or m.group(1) not in _CODES or not _NAME_RE.fullmatch(n) or n in names:
                raise ValueError(f"{name}: bad field {t!r} {n!r}")
            names.add(n)
            k = int(m.group(2)) if m.group(2) else 1
            if k < 1:
                raise ValueError(f"{name}: array {t!r} must have a length >= 1")
            codes.append(f"{k}{_CODES[m.group(1)]}" if m.group(1) != "char" else f"{k}s")
            width += 1 if m.group(1) == "char" else k
        self.name = name
        self.fields = fields
        self._payload = "".join(codes)
        self.size = struct.calcsize("<" + self._payload)
        self.width = width
        self.text = name + ":" + "".join(f"{t} {n};" for t, n in fields)
        if self.size + 2 > _MAX_PAYLOAD:
            raise ValueError(f"{name}: {self.size} bytes is too large for one message")

    def data_struct(self) -> struct.Struct:
        """Packs ``(msg_size, 'D', msg_id, *values)``: one whole data message."""
        return struct.Struct("<HBH" + self._payload)


class UlogWriter:
    """Writes one ULog file to ``f`` (a binary file object, opened and owned by the caller;
    :meth:`close` flushes it but does not close it).

    Use: :meth:`add_format`, :meth:`info`, :meth:`param` (the definitions), then
    :meth:`subscribe` per topic (which ends the definitions: no format after it), then
    :meth:`write` / :meth:`log` / :meth:`tick` as the flight goes, :meth:`close` at the end.
    ``start_us``: the header's start timestamp (the log's clock, us). ``flush_period_us``:
    :meth:`tick` flushes when the clock it is given has moved this far since the last flush.
    """

    def __init__(self, f: BinaryIO, start_us: int = 0, *, flush_period_us: int = 1_000_000) -> None:
        self.f = f
        self._formats: dict[str, UlogFormat] = {}
        self._structs: list[struct.Struct] = []  # by msg_id
        self._sizes: list[int] = []
        self._data_section = False
        self._closed = False
        self.flush_period_us = int(flush_period_us)
        self._last_flush_us = int(start_us)
        self.messages = 0  # data messages written
        self.flushes = 0
        f.write(HEADER_MAGIC + bytes((VERSION,)) + struct.pack("<Q", int(start_us)))
        f.write(_FLAG_BITS)

    @classmethod
    def appending(cls, f: BinaryIO, formats, *, flush_period_us: int = 1_000_000) -> UlogWriter:
        """A writer that continues a file another writer started: ``formats`` the
        ``(name, fields)`` that one defined and subscribed, in the order it subscribed them
        (their message ids), and ``f`` open at the end of that file. Writes no header; only
        data, strings and flushes follow."""
        self = cls.__new__(cls)
        self.f = f
        self._formats = {}
        self._structs, self._sizes = [], []
        for name, fields in formats:
            fmt = UlogFormat(name, fields)
            self._formats[name] = fmt
            self._structs.append(fmt.data_struct())
            self._sizes.append(fmt.size + 2)
        self._data_section = True
        self._closed = False
        self.flush_period_us = int(flush_period_us)
        self._last_flush_us = 0
        self.messages = self.flushes = 0
        return self

    # -- definitions -------------------------------------------------------------------
    def add_format(self, name: str, fields) -> UlogFormat:
        """Define the format ``name`` with ``fields`` (``(type, name)`` pairs; the first is
        ``('uint64_t', 'timestamp')``). Only before the first subscription."""
        if self._data_section:
            raise RuntimeError("formats must all be defined before the first subscription")
        if name in self._formats:
            raise ValueError(f"format {name!r} defined twice")
        fmt = UlogFormat(name, fields)
        self._formats[name] = fmt
        self._message(ord("F"), fmt.text.encode("ascii"))
        return fmt

    def info(self, key: str, value) -> None:
        """An info message: ``value`` a str (as ``char[len] key``), an int (``int32_t``) or a
        float (``float``)."""
        if isinstance(value, str):
            raw = value.encode("utf-8")
            self._keyed(ord("I"), f"char[{len(raw)}] {key}", raw)
        else:
            self._typed(ord("I"), key, value)

    def param(self, name: str, value) -> None:
        """A parameter: an int or bool as ``int32_t``, a float as ``float``. Before the first
        subscription it is an initial value; after it, a change at the current time."""
        self._typed(ord("P"), name, value)

    def _typed(self, mtype: int, key: str, value) -> None:
        if isinstance(value, (bool, int)):
            self._keyed(mtype, f"int32_t {key}", struct.pack("<i", int(value)))
        else:
            self._keyed(mtype, f"float {key}", struct.pack("<f", float(value)))

    def _keyed(self, mtype: int, key: str, raw: bytes) -> None:
        k = key.encode("ascii")
        if len(k) > 255:
            raise ValueError(f"key too long: {key!r}")
        self._message(mtype, bytes((len(k),)) + k + raw)

    # -- data ----------------------------------------------------------------------------
    def subscribe(self, name: str, multi_id: int = 0) -> int:
        """Subscribe to the format ``name`` (instance ``multi_id``); returns the message id
        that :meth:`write` takes. The first call ends the definitions section."""
        fmt = self._formats[name]
        msg_id = len(self._structs)
        if msg_id > 0xFFFF:
            raise ValueError("too many subscriptions")
        self._data_section = True
        self._message(ord("A"), struct.pack("<BH", int(multi_id), msg_id) + name.encode("ascii"))
        self._structs.append(fmt.data_struct())
        self._sizes.append(fmt.size + 2)
        return msg_id

    def write(self, msg_id: int, values) -> None:
        """One sample of subscription ``msg_id``: ``values`` the fields in order, arrays
        flattened, ``timestamp`` (int us) first. Raises ``struct.error`` on a wrong count or
        a value of the wrong type (nothing is written then)."""
        self.f.write(self._structs[msg_id].pack(self._sizes[msg_id], 68, msg_id, *values))
        self.messages += 1

    def log(self, level: str | int, t_us: int, text: str) -> None:
        """A logged string (as PX4 writes its console messages), ``level`` a name of
        :data:`LOG_LEVELS` or its code."""
        lv = LOG_LEVELS[level] if isinstance(level, str) else int(level)
        raw = text.encode("utf-8")[: _MAX_PAYLOAD - 9]
        self._message(ord("L"), struct.pack("<BQ", lv, int(t_us)) + raw)

    def tick(self, now_us: int) -> bool:
        """Flush if ``flush_period_us`` has passed since the last flush on the caller's clock
        ``now_us``; returns whether it flushed."""
        if now_us - self._last_flush_us < self.flush_period_us:
            return False
        self.flush(now_us)
        return True

    def flush(self, now_us: int | None = None) -> None:
        """A sync marker, then the file's buffer out to the operating system."""
        if self._closed:
            return
        if self._data_section:
            self._message(ord("S"), SYNC_MAGIC)
        self.f.flush()
        self.flushes += 1
        if now_us is not None:
            self._last_flush_us = int(now_us)

    def close(self) -> None:
        """Flush; the file stays open (the caller's)."""
        if not self._closed:
            self.flush()
            self._closed = True

    def _message(self, mtype: int, payload: bytes) -> None:
        if len(payload) > _MAX_PAYLOAD:
            raise ValueError(f"message of {len(payload)} bytes is too large")
        self.f.write(struct.pack("<HB", len(payload), mtype) + payload)
