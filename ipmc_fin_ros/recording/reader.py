"""Read rosbag2-style MCAP files record by record, recovering what is complete (no rclpy).

The reader never relies on the summary section: it walks the data section from the start, so a
file cut off by a crash (no footer) or with bytes appended yields every complete chunk, and
:attr:`McapBag.report` says how many messages were recovered and how many bytes could not be
read. A bag directory (with ``metadata.yaml``) is accepted in place of a file.
"""

from __future__ import annotations

import heapq
import mmap
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from ipmc_fin_ros import yamlio

from ..errors import ConfigError

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
_KNOWN_OPS = frozenset(range(1, 16))

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")


class McapFormatError(ValueError):
    """A record could not be parsed."""


@dataclass
class ChannelInfo:
    """One recorded topic."""

    id: int
    topic: str
    message_encoding: str
    schema_id: int
    metadata: dict[str, str]
    schema_name: str = ""
    schema_encoding: str = ""
    schema_text: str = ""

    @property
    def type_name(self) -> str:
        """``pkg/msg/Type`` of the topic (schema name)."""
        return self.schema_name


class RawMessage(NamedTuple):
    """One recorded message: serialized bytes and timestamps [ns]."""

    channel: ChannelInfo
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class ReadReport:
    """What a pass over the file found.

    Attributes
    ----------
    file_size : int
        Bytes in the file.
    messages : int
        Messages recovered.
    chunks_ok, chunks_bad : int
        Chunks decoded / chunks that failed (bad compression, CRC or length).
    bytes_read : int
        Bytes of complete, valid records.
    bytes_unreadable : int
        Bytes of the file not covered by valid records (truncated tail, garbage, bad chunks).
    complete : bool
        The file ends with a valid footer and magic and nothing was unreadable.
    problems : list of str
        Human-readable description of each problem, in file order.
    metadata : dict
        ``name -> {key: value}`` of the file's metadata records.
    """

    file_size: int = 0
    messages: int = 0
    chunks_ok: int = 0
    chunks_bad: int = 0
    bytes_read: int = 0
    bytes_unreadable: int = 0
    complete: bool = False
    footer_seen: bool = False
    orphan_messages: int = 0
    problems: list[str] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    def summary(self) -> str:
        """One line describing the recovery."""
        state = "complete" if self.complete else "INCOMPLETE"
        text = (
            f"{state}: {self.messages} messages recovered from {self.chunks_ok} chunks; "
            f"{self.bytes_unreadable} of {self.file_size} bytes unreadable"
        )
        if self.chunks_bad:
            text += f", {self.chunks_bad} bad chunks"
        if self.problems:
            text += f" ({self.problems[0]})"
        return text


def _str(buf: Any, o: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, o)
    o += 4
    if o + n > len(buf):
        raise McapFormatError("string runs past record")
    return bytes(buf[o:o + n]).decode("utf-8"), o + n


def _bytes(buf: Any, o: int, width: Any = _U32) -> tuple[bytes, int]:
    (n,) = width.unpack_from(buf, o)
    o += width.size
    if o + n > len(buf):
        raise McapFormatError("byte array runs past record")
    return bytes(buf[o:o + n]), o + n


def _map(buf: Any, o: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, o)
    o += 4
    end = o + n
    out: dict[str, str] = {}
    while o < end:
        k, o = _str(buf, o)
        v, o = _str(buf, o)
        out[k] = v
    return out, end


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return bytes(zstandard.ZstdDecompressor().decompress(data, max_output_size=size))
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise McapFormatError(f"unsupported chunk compression {compression!r}")


def resolve_bag_path(path: str | Path) -> Path:
    """Return the MCAP file of a path that is a file or a rosbag2 bag directory."""
    p = Path(path)
    if p.is_dir():
        meta = p / "metadata.yaml"
        if meta.is_file():
            try:
                doc = yamlio.safe_load(meta.read_text(encoding="utf-8"))
                files = doc["rosbag2_bagfile_information"]["relative_file_paths"]
                if files and (p / files[0]).is_file():
                    return p / files[0]
            except (yamlio.YAMLError, KeyError, TypeError):
                pass
        found = sorted(p.glob("*.mcap"))
        if not found:
            raise ConfigError("file", f"{p} is a directory without an .mcap file")
        return found[0]
    if not p.is_file():
        raise ConfigError("file", f"{p} does not exist")
    return p


class McapBag:
    """A rosbag2-style MCAP recording opened for sequential, recovering reads.

    Parameters
    ----------
    path : str or pathlib.Path
        ``.mcap`` file or bag directory.

    Raises
    ------
    ConfigError
        The path does not exist or is not an MCAP file.
    """

    def __init__(self, path: str | Path, scan: bool = True) -> None:
        self.path = resolve_bag_path(path)
        with open(self.path, "rb") as f:
            head = f.read(len(MAGIC))
            if head != MAGIC:
                raise ConfigError("file", f"{self.path} is not an MCAP file (bad magic)")
            f.seek(0, 2)
            self._size = f.tell()
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.profile = ""
        self.report = ReadReport(file_size=self._size)
        # (first log time, last log time, is_chunk, record body start, record end) of every
        # readable chunk and of every message outside chunks, in file order (from the scan)
        self._spans: list[tuple[int, int, bool, int, int]] = []
        self._scanned = False
        # one pass to learn channels and counts (schemas/channels may be inside chunks);
        # without it, channels and report fill in during the first messages(update_report=True)
        if scan:
            self._scan()

    def _scan(self) -> None:
        for _ in self._iter(set(), collect=True):
            pass

    # ---------------------------------------------------------------------------------------
    @property
    def topics(self) -> dict[str, ChannelInfo]:
        """Topic name -> channel (the first channel of a topic recorded with several types)."""
        out: dict[str, ChannelInfo] = {}
        for cid in sorted(self.channels):
            out.setdefault(self.channels[cid].topic, self.channels[cid])
        return out

    @property
    def log_time_range(self) -> tuple[int, int] | None:
        """(earliest, latest) ``log_time`` [ns] of the recovered messages; None if none."""
        if not self._scanned:
            self._scan()
        if not self._spans:
            return None
        return min(s[0] for s in self._spans), max(s[1] for s in self._spans)

    def messages(
        self,
        topics: list[str] | None = None,
        update_report: bool = False,
        log_time_order: bool = False,
    ) -> Iterator[RawMessage]:
        r"""Yield recovered messages in file order, or in log-time order.

        Parameters
        ----------
        topics : list of str, optional
            Only these topics.
        update_report : bool
            Rebuild :attr:`report` during this pass (for a bag opened with ``scan=False``).
        log_time_order : bool
            Yield by ``log_time`` (ties in file order) instead of file order: chunks are merged
            by their time ranges, so only the chunks whose ranges overlap are held in memory.

        Examples
        --------
        A file whose second chunk holds earlier messages than its first:

        >>> import tempfile, os
        >>> from ipmc_fin_ros.recording import BagWriter
        >>> d = tempfile.mkdtemp()
        >>> w = BagWriter(os.path.join(d, "o.mcap"))
        >>> ch = w.add_topic("/t", "std_msgs/msg/Empty", definition="")
        >>> for t in (30, 40):
        ...     w.write(ch, b"\x00\x01\x00\x00\x00", t)
        >>> w.flush()
        >>> for t in (10, 35):
        ...     w.write(ch, b"\x00\x01\x00\x00\x00", t)
        >>> w.close()
        >>> bag = McapBag(w.path)
        >>> [m.log_time for m in bag.messages()]
        [30, 40, 10, 35]
        >>> [m.log_time for m in bag.messages(log_time_order=True)]
        [10, 30, 35, 40]
        >>> os.remove(w.path); os.rmdir(d)
        """
        wanted = set(topics) if topics is not None else None
        if not log_time_order:
            yield from self._iter(wanted, collect=update_report)
            return
        if update_report or not self._scanned:
            self._scan()
        yield from self._ordered(wanted)

    def _ordered(self, wanted: set[str] | None) -> Iterator[RawMessage]:
        spans = sorted(range(len(self._spans)), key=lambda i: (self._spans[i][0], i))
        heap: list[tuple[int, int, int, RawMessage]] = []
        with open(self.path, "rb") as f, \
                mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            buf = memoryview(mm)
            try:
                k = 0
                while k < len(spans) or heap:
                    # load every span that may hold a message before the earliest held one
                    while k < len(spans) and (not heap or self._spans[spans[k]][0] <= heap[0][0]):
                        idx = spans[k]
                        _, _, is_chunk, body, end = self._spans[idx]
                        if is_chunk:
                            msgs = self._chunk(buf, body, end, wanted, None)
                        else:
                            m = self._message(buf, body, end, wanted, None)
                            msgs = [] if m is None else [m]
                        for j, m in enumerate(msgs):
                            heapq.heappush(heap, (m.log_time, idx, j, m))
                        k += 1
                    if heap:
                        yield heapq.heappop(heap)[3]
            finally:
                del buf

    # ---------------------------------------------------------------------------------------
    def _add_schema(self, buf: Any, o: int) -> None:
        (sid,) = _U16.unpack_from(buf, o)
        name, o = _str(buf, o + 2)
        enc, o = _str(buf, o)
        data, o = _bytes(buf, o)
        self.schemas[sid] = (name, enc, data.decode("utf-8", errors="replace"))
        for ch in self.channels.values():
            if ch.schema_id == sid and not ch.schema_name:
                ch.schema_name, ch.schema_encoding, ch.schema_text = self.schemas[sid]

    def _add_channel(self, buf: Any, o: int) -> None:
        (cid,) = _U16.unpack_from(buf, o)
        (sid,) = _U16.unpack_from(buf, o + 2)
        topic, o = _str(buf, o + 4)
        enc, o = _str(buf, o)
        meta, o = _map(buf, o)
        if cid in self.channels:
            return
        ch = ChannelInfo(cid, topic, enc, sid, meta)
        if sid in self.schemas:
            ch.schema_name, ch.schema_encoding, ch.schema_text = self.schemas[sid]
        self.channels[cid] = ch

    def _records(self, buf: Any, start: int, end: int) -> Iterator[tuple[int, int, int]]:
        """Yield (opcode, content start, content end) of the records inside a chunk."""
        o = start
        while o + 9 <= end:
            op, n = _REC.unpack_from(buf, o)
            o += 9
            if o + n > end:
                raise McapFormatError("record runs past chunk end")
            yield op, o, o + n
            o += n
        if o != end:
            raise McapFormatError("trailing bytes in chunk")

    def _iter(self, wanted: set[str] | None, collect: bool) -> Iterator[RawMessage]:  # noqa: C901
        rep = ReadReport(file_size=self._size) if collect else None
        spans: list[tuple[int, int, bool, int, int]] = []
        with open(self.path, "rb") as f:
            if self._size == 0:
                return
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                buf = memoryview(mm)
                try:
                    o = len(MAGIC)
                    if rep:
                        rep.bytes_read = len(MAGIC)
                    while True:
                        if o == self._size:
                            if rep:
                                rep.problems.append("file ends without footer (truncated)")
                            break
                        if o + 9 > self._size:
                            if rep:
                                rep.problems.append(f"truncated record header at byte {o}")
                            break
                        op, n = _REC.unpack_from(buf, o)
                        if op not in _KNOWN_OPS:
                            if rep:
                                rep.problems.append(f"unknown data at byte {o} (opcode {op:#x})")
                            break
                        body = o + 9
                        if body + n > self._size:
                            if rep:
                                rep.problems.append(
                                    f"record (opcode {op:#x}) at byte {o} cut off: needs {n} "
                                    f"bytes, {self._size - body} present"
                                )
                            break
                        rec_end = body + n
                        if op == OP_CHUNK:
                            try:
                                msgs = self._chunk(buf, body, rec_end, wanted, rep)
                            except (McapFormatError, struct.error, UnicodeDecodeError,
                                    Exception) as exc:  # noqa: BLE001 (any codec error)
                                if rep:
                                    rep.chunks_bad += 1
                                    rep.problems.append(f"bad chunk at byte {o}: {exc}")
                                    rep.bytes_unreadable += rec_end - o
                                o = rec_end
                                continue
                            if rep:
                                rep.chunks_ok += 1
                                rep.bytes_read += rec_end - o
                                t0, t1 = struct.unpack_from("<QQ", buf, body)
                                spans.append((t0, t1, True, body, rec_end))
                            yield from msgs
                        else:
                            try:
                                if op == OP_HEADER:
                                    self.profile, _ = _str(buf, body)
                                elif op == OP_SCHEMA:
                                    self._add_schema(buf, body)
                                elif op == OP_CHANNEL:
                                    self._add_channel(buf, body)
                                elif op == OP_MESSAGE:
                                    m = self._message(buf, body, rec_end, wanted, rep)
                                    if rep:
                                        (lt,) = _U64.unpack_from(buf, body + 6)
                                        spans.append((lt, lt, False, body, rec_end))
                                    if m is not None:
                                        yield m
                                elif op == OP_METADATA and rep:
                                    name, p = _str(buf, body)
                                    rep.metadata[name], _ = _map(buf, p)
                            except (McapFormatError, struct.error, UnicodeDecodeError) as exc:
                                if rep:
                                    rep.problems.append(f"bad record at byte {o}: {exc}")
                                    rep.bytes_unreadable += rec_end - o
                                o = rec_end
                                continue
                            if rep:
                                rep.bytes_read += rec_end - o
                            if op == OP_FOOTER:
                                o = rec_end
                                if bytes(buf[o:o + len(MAGIC)]) == MAGIC:
                                    o += len(MAGIC)
                                    if rep:
                                        rep.footer_seen = True
                                        rep.bytes_read += len(MAGIC)
                                        if o < self._size:
                                            rep.problems.append(
                                                f"{self._size - o} bytes after the end magic"
                                            )
                                else:
                                    if rep:
                                        rep.problems.append("footer not followed by magic")
                                break
                        o = rec_end
                finally:
                    del buf
        if rep:
            rep.bytes_unreadable = self._size - rep.bytes_read
            rep.complete = rep.footer_seen and rep.bytes_unreadable == 0 and not rep.problems
            self.report = rep
            self._spans = spans
            self._scanned = True

    def _message(
        self, buf: Any, start: int, end: int, wanted: set[str] | None, rep: ReadReport | None
    ) -> RawMessage | None:
        cid, seq, log_t, pub_t = _MSG.unpack_from(buf, start)
        ch = self.channels.get(cid)
        if ch is None:
            if rep:
                rep.orphan_messages += 1
            return None
        if rep:
            rep.messages += 1
        if wanted is not None and ch.topic not in wanted:
            return None
        return RawMessage(ch, log_t, pub_t, seq, bytes(buf[start + _MSG.size:end]))

    def _chunk(
        self, buf: Any, start: int, end: int, wanted: set[str] | None, rep: ReadReport | None
    ) -> list[RawMessage]:
        _, _, usize, crc = _CHUNK_HEAD.unpack_from(buf, start)
        comp, o = _str(buf, start + _CHUNK_HEAD.size)
        (clen,) = _U64.unpack_from(buf, o)
        o += 8
        if o + clen > end:
            raise McapFormatError("chunk records run past the record")
        data = _decompress(comp, bytes(buf[o:o + clen]), usize)
        if len(data) != usize:
            raise McapFormatError("chunk size mismatch")
        if crc and zlib.crc32(data) != crc:
            raise McapFormatError("chunk CRC mismatch")
        out: list[RawMessage] = []
        count = orphans = 0
        for op, s, e in self._records(data, 0, len(data)):
            if op == OP_MESSAGE:
                cid, seq, log_t, pub_t = _MSG.unpack_from(data, s)
                ch = self.channels.get(cid)
                if ch is None:
                    orphans += 1
                    continue
                count += 1
                if wanted is None or ch.topic in wanted:
                    out.append(RawMessage(ch, log_t, pub_t, seq, data[s + _MSG.size:e]))
            elif op == OP_SCHEMA:
                self._add_schema(data, s)
            elif op == OP_CHANNEL:
                self._add_channel(data, s)
        if rep:
            rep.messages += count
            rep.orphan_messages += orphans
        return out
