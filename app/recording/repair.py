"""MCAP files cut short by a crash: read record by record, and rewritten complete (`handmap recording repair`).

A recorder killed while recording (SIGKILL, a crash, power loss) leaves an MCAP file without its
summary and footer that ends inside the chunk it was filling: `mcap`'s indexed reader (`make_reader`)
refuses it. Every record before the torn one is intact, though. `RecordScan` reads them in file order
(the records of a chunk in place of the chunk, CRCs checked) and stops at the torn tail, saying how
many bytes it left; `repair` writes them into a new, complete MCAP file (summary, indexes, statistics).
handmap's recorders close a chunk at least every `CHUNK_S` (app/recording/streams.py), so what a crash
loses is the messages of the last fraction of a second.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from app.errors import TrajectoryFileError


class RecordScan:
    """The records of one MCAP file in file order, complete or cut short; iterate once.

    After the iteration: `complete` (it ended with its footer), `read_bytes` (through the last complete
    record) and `size` [bytes]."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.size = 0
        self.read_bytes = 0
        self.complete = False

    @property
    def lost_bytes(self) -> int:
        """The bytes of the torn record at the end (0 for a complete file)."""
        return self.size - self.read_bytes

    def __iter__(self) -> Iterator[Any]:
        """Header, Schema, Channel, Message, Metadata, ... records (mcap.records); raises TrajectoryFileError
        for a file that cannot be read, is not MCAP, or has a corrupt record before its end."""
        from mcap.exceptions import EndOfFile, McapError
        from mcap.records import Footer
        from mcap.stream_reader import StreamReader

        try:
            with self.path.open("rb") as fh:
                self.size = self.path.stat().st_size
                try:
                    for record in StreamReader(fh, validate_crcs=True).records:
                        self.read_bytes = fh.tell()
                        self.complete = isinstance(record, Footer)
                        yield record
                    self.read_bytes = fh.tell()  # the closing magic
                except EndOfFile:
                    self.complete = False  # cut short: its tail is a record's start
        except OSError as e:
            raise TrajectoryFileError(f"{self.path}: cannot read: {e.strerror}") from None
        except (McapError, ValueError) as e:  # bad magic, a CRC mismatch, a record that does not parse
            raise TrajectoryFileError(
                f"{self.path}: not a readable MCAP file ({type(e).__name__}: {e}) after byte {self.read_bytes}; "
                "a recording cut short by a crash reads up to its last complete chunk, this one is damaged"
            ) from None

    def describe_end(self) -> str:
        """How the file ended: `complete`, `cut short: no summary` (its writer stopped between two records)
        or `cut short: the last 40213 of 912345 bytes are an unfinished record (left out)`."""
        if self.complete:
            return "complete"
        if not self.lost_bytes:
            return "cut short: no summary"
        return f"cut short: the last {self.lost_bytes} of {self.size} bytes are an unfinished record (left out)"


@dataclass(frozen=True)
class RepairReport:
    """What `repair` kept: messages per topic, the span of their log times [ns], how the source ended."""

    source: Path
    target: Path
    counts: dict[str, int]
    first_ns: int
    last_ns: int
    source_end: str  # RecordScan.describe_end()

    def describe(self) -> str:
        """One line for the whole, then one per topic."""
        seconds = (self.last_ns - self.first_ns) / 1e9 if self.counts else 0.0
        lines = [
            f"{self.source} ({self.source_end}) -> {self.target}: kept {sum(self.counts.values())} messages "
            f"over {seconds:.2f} s of log time"
        ]
        lines += [f"{topic}: {n} messages" for topic, n in self.counts.items()]
        return "\n".join(lines)


def repair(source: str | Path, target: IO[bytes], target_path: Path) -> RepairReport:
    """Every complete record of the MCAP file source (a header, schemas, channels, metadata, attachments,
    messages: their times and sequences as they were) rewritten into target (a new file, open for binary
    writing; closed here) as a complete MCAP file; returns what it kept. The source is never changed."""
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import Writer

    scan = RecordScan(source)
    writer = Writer(target)
    schemas: dict[int, int] = {0: 0}  # the source's ids -> target's
    channels: dict[int, int] = {}
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    first_ns, last_ns = 2**64, 0
    started = finished = False
    try:
        for record in scan:
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                started = True
            elif not started:
                raise TrajectoryFileError(f"{scan.path}: its first record is a {type(record).__name__}, not a Header")
            elif isinstance(record, Schema) and record.id not in schemas:
                schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, (Channel, Message)) and _unknown(record, schemas, channels):
                raise TrajectoryFileError(f"{scan.path}: {_unknown(record, schemas, channels)}; the file is damaged")
            elif isinstance(record, Channel) and record.id not in channels:
                channels[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schemas[record.schema_id], record.metadata
                )
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                writer.add_message(
                    channels[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
                )
                topic = topics[record.channel_id]
                counts[topic] = counts.get(topic, 0) + 1
                first_ns, last_ns = min(first_ns, record.log_time), max(last_ns, record.log_time)
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, record.metadata)
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
            # the rest (message and chunk indexes, statistics, summary offsets, data end, footer) is rewritten
        if not started:
            raise TrajectoryFileError(f"{scan.path}: no complete MCAP header; there is nothing to repair")
        writer.finish()
        finished = True
    finally:
        target.close()
        if not finished:
            target_path.unlink(missing_ok=True)  # a new file of ours: nothing half-written is left behind
    return RepairReport(Path(source), target_path, counts, first_ns if counts else 0, last_ns, scan.describe_end())


def _unknown(record: Any, schemas: dict[int, int], channels: dict[int, int]) -> str:
    """What a Channel or Message record refers to that came before it in no record ("" if nothing)."""
    from mcap.records import Channel

    if isinstance(record, Channel):
        return (
            ""
            if record.schema_id in schemas
            else f"channel {record.id} names schema {record.schema_id}, not in the file"
        )
    return "" if record.channel_id in channels else f"a message on channel {record.channel_id}, not in the file"
