"""A cut-off recording (no footer: the run was killed) read up to its last whole record, and rewritten whole.

The writer process finishes a chunk and flushes it at least every 100 ms of session time
(:data:`~exoframe.recording.writer.FLUSH_PERIOD_S`), so a killed run's ``run.mcap`` is its header and whole
chunks, perhaps followed by part of the next record. :func:`scan` reads the records in file order with the
``mcap`` library's stream reader (CRCs checked) until the first one that is cut off or does not check; that
and everything behind it is what was cut. :func:`recover` writes the readable part as a clean, indexed MCAP
file (same schemas, channels, messages, attachments and metadata, with a summary and footer), which every
MCAP reader (and exoframe's :class:`~exoframe.recording.reader.Recording`) opens.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Scan:
    """What :func:`scan` read of a recording: its records up to the cut, and where the cut is.

    Attributes:
        path: the file read.
        file_bytes: its size, bytes.
        kept_bytes: bytes up to the end of the last whole record (the rest was cut).
        complete: True when the file ended with its footer (nothing cut).
        reason: what stopped the reading ("" when complete): a record cut off, or one that does not check.
        profile, library: the header's.
        schemas, channels: by their id (mcap records).
        messages: the messages in file order (mcap ``Message`` records).
        attachments, metadata: mcap records, in file order.
    """

    path: Path
    file_bytes: int = 0
    kept_bytes: int = 0
    complete: bool = False
    reason: str = ""
    profile: str = ""
    library: str = ""
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    messages: list = field(default_factory=list)
    attachments: list = field(default_factory=list)
    metadata: list = field(default_factory=list)

    @property
    def cut_bytes(self) -> int:
        """Bytes after the last whole record."""
        return self.file_bytes - self.kept_bytes

    @property
    def last_message_s(self) -> float | None:
        """The last readable message's log time, s (None: no message)."""
        return max(m.log_time for m in self.messages) * 1e-9 if self.messages else None

    def describe(self) -> str:
        """One line: what was kept and what was cut."""
        t = self.last_message_s
        upto = f"messages up to t={t:.3f} s" if t is not None else "no messages"
        return (f"truncated recording (no footer: the run was cut off): read {len(self.messages)} {upto}, "
                f"{self.kept_bytes} of {self.file_bytes} bytes; {self.cut_bytes} bytes after the last whole "
                f"record cut ({self.reason})")


def scan(path: str | Path) -> Scan:
    """Read ``path``'s records in file order up to the first cut-off or failing one (see the module)."""
    from mcap.records import (
        Attachment,
        Channel,
        DataEnd,
        Footer,
        Header,
        Message,
        Metadata,
        Schema,
    )
    from mcap.stream_reader import StreamReader

    p = Path(path)
    out = Scan(path=p, file_bytes=p.stat().st_size)
    with open(p, "rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        consumed = getattr(reader, "_stream", None)  # mcap's ReadDataStream: .count = bytes read so far
        try:
            for rec in reader.records:
                if isinstance(rec, Message):
                    out.messages.append(rec)
                elif isinstance(rec, Schema):
                    out.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    out.channels[rec.id] = rec
                elif isinstance(rec, Attachment):
                    out.attachments.append(rec)
                elif isinstance(rec, Metadata):
                    out.metadata.append(rec)
                elif isinstance(rec, Header):
                    out.profile, out.library = rec.profile, rec.library
                elif isinstance(rec, DataEnd):
                    out.kept_bytes = consumed.count
                elif isinstance(rec, Footer):
                    out.complete = True
                # a chunk's records come out once the whole chunk is read and checked: every record
                # yielded so far ends at or before this position
                if not out.complete:
                    out.kept_bytes = consumed.count
        except Exception as err:  # the cut-off (EndOfFile) or failing record: the end of what can be read
            name = type(err).__name__
            out.reason = ("the last record is cut off" if name in ("EndOfFile", "RecordLengthLimitExceeded")
                          else f"a record does not check: {name}: {' '.join(str(err).split())}")
    if out.complete:
        out.kept_bytes = out.file_bytes
    elif out.kept_bytes >= out.file_bytes:
        out.reason = "the file ends after a whole record, without its summary and footer"
    return out


def recover(path: str | Path, out_path: str | Path) -> Scan:
    """Write ``path``'s readable part (:func:`scan`) to ``out_path`` as a complete MCAP file; returns the scan.

    Messages keep their channel, log and publish times, sequence and bytes; channels their topic, encoding
    and metadata; schemas their name, encoding and data; attachments and metadata records are copied."""
    from mcap.writer import CompressionType, Writer

    s = scan(path)
    out_path = Path(out_path)
    if out_path.resolve() == Path(path).resolve():
        raise ValueError(f"{out_path}: the recovered copy must not overwrite the recording it is read from")
    with open(out_path, "wb") as f:
        w = Writer(f, compression=CompressionType.LZ4)
        w.start(profile=s.profile, library=s.library or "exoframe record recover")
        schema_ids = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in s.schemas.items()}
        channel_ids = {cid: w.register_channel(ch.topic, ch.message_encoding, schema_ids.get(ch.schema_id, 0),
                                               dict(ch.metadata)) for cid, ch in s.channels.items()}
        for m in s.metadata:
            w.add_metadata(m.name, dict(m.metadata))
        for a in s.attachments:
            w.add_attachment(create_time=a.create_time, log_time=a.log_time, name=a.name,
                             media_type=a.media_type, data=a.data)
        for m in s.messages:
            if m.channel_id in channel_ids:
                w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
    return s
