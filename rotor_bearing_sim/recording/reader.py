"""
Read a recording into numpy arrays, fast, including unfinished (truncated) files.

The file is scanned linearly record by record (no summary needed), so a file cut by SIGKILL or
power loss is read up to its last complete chunk; ``Recording.recovery`` says how much was
recovered. PointCloud2 payloads are decoded per topic with numpy: the CDR header of the first
block fixes the layout, later blocks with an identical header (only the stamp differs) are
sliced at the same offset, joined per chunk and viewed as one structured array.
"""

from dataclasses import dataclass, field
import json
import os
import re
import struct
from typing import Dict, List, Optional, Tuple
import warnings

import numpy as np
import zstandard

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
POINTCLOUD2 = 'sensor_msgs/msg/PointCloud2'
FLOAT64_MSG = 'std_msgs/msg/Float64'
RUN_METADATA_NAME = 'rotor_bearing_sim'
VIBRATION_FIELDS = ('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay')
# PointField datatype -> numpy base type
_POINTFIELD_TYPES = {1: 'i1', 2: 'u1', 3: 'i2', 4: 'u2', 5: 'i4', 6: 'u4', 7: 'f4', 8: 'f8'}
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_RECORD_HEAD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')
_ROLLER_FIELD_RE = re.compile(r'^(.*?)_?(\d+)$')


class RecordingReadError(Exception):
    """A recording cannot be read (missing, not MCAP, nothing recoverable)."""

    def __init__(self, path: str, reason: str):
        super().__init__("cannot read recording '%s': %s" % (path, reason))
        self.path = path
        self.reason = reason


@dataclass
class Recovery:
    """How much of a file was read: complete, or up to its last complete chunk."""

    complete: bool
    bytes_read: int
    file_size: int
    chunks: int
    messages: int
    problem: str = ''

    def describe(self) -> str:
        """Return a one-line summary."""
        if self.complete:
            return 'complete file: %d messages in %d chunks' % (self.messages, self.chunks)
        return ('unfinished file: recovered %d messages in %d complete chunks, %d of %d bytes '
                '(%.1f %%)%s' % (self.messages, self.chunks, self.bytes_read, self.file_size,
                                 100.0 * self.bytes_read / max(self.file_size, 1),
                                 '; ' + self.problem if self.problem else ''))


@dataclass
class Channel:
    """One topic of a recording."""

    channel_id: int
    topic: str
    schema_name: str
    message_encoding: str
    metadata: Dict[str, str]


@dataclass
class _PointCloudLayout:
    """The fixed part of one topic's PointCloud2 CDR payloads."""

    prefix: np.ndarray      # payload bytes after the stamp up to the data bytes (uint8)
    mask: np.ndarray        # 1 where a prefix byte is significant, 0 on CDR padding
    data_start: int         # offset of the data bytes in the payload
    data_length: int
    total_length: int       # payload length
    dtype: np.dtype
    rows: int


class _ByteBuffer:
    """A growable byte buffer in numpy memory (large numpy allocations get huge pages)."""

    def __init__(self, capacity: int = 1 << 20):
        self._array = np.empty(capacity, dtype=np.uint8)
        self.size = 0

    def reserve(self, capacity: int) -> None:
        """Make room for capacity bytes in all (one allocation when known up front)."""
        if capacity > len(self._array):
            grown = np.empty(capacity, dtype=np.uint8)
            grown[:self.size] = self._array[:self.size]
            self._array = grown

    def append(self, data) -> None:
        """Append bytes (any buffer)."""
        piece = np.frombuffer(data, dtype=np.uint8)
        end = self.size + len(piece)
        if end > len(self._array):
            grown = np.empty(max(end, 2 * len(self._array)), dtype=np.uint8)
            grown[:self.size] = self._array[:self.size]
            self._array = grown
        self._array[self.size:end] = piece
        self.size = end

    def view(self) -> np.ndarray:
        """Return the bytes written so far (a view)."""
        return self._array[:self.size]


@dataclass
class _TopicData:
    """Per-topic accumulation while scanning."""

    layout: Optional[_PointCloudLayout] = None
    data: _ByteBuffer = field(default_factory=_ByteBuffer)  # all rows, as in the payloads
    stamps: bytearray = field(default_factory=bytearray)    # (sec int32, nanosec uint32)
    rows: List[int] = field(default_factory=list)           # rows per block
    log_times: List[int] = field(default_factory=list)
    payloads: List[bytes] = field(default_factory=list)        # non-PointCloud2 messages


def _string(buf, pos: int) -> Tuple[str, int]:
    n = _U32.unpack_from(buf, pos)[0]
    return bytes(buf[pos + 4:pos + 4 + n]).decode('utf-8'), pos + 4 + n


def _string_map(buf, pos: int) -> Tuple[Dict[str, str], int]:
    n = _U32.unpack_from(buf, pos)[0]
    end, pos, out = pos + 4 + n, pos + 4, {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    return out, end


def _align(pos: int, n: int) -> int:
    """Align a CDR payload offset (counted after the 4-byte encapsulation header)."""
    return 4 + (((pos - 4) + n - 1) // n) * n


def parse_pointcloud2(payload) -> Dict:
    """
    Parse a PointCloud2 CDR payload (little-endian) into its fields; data as offsets.

    'padding' lists the (start, end) offsets of CDR alignment bytes, whose content is
    undefined (rclpy leaves them uninitialised).
    """
    if bytes(payload[:2]) != b'\x00\x01':
        raise ValueError('not a little-endian CDR payload')
    padding = []

    def align(pos):
        aligned = _align(pos, 4)
        if aligned > pos:
            padding.append((pos, aligned))
        return aligned

    sec, nanosec = struct.unpack_from('<iI', payload, 4)
    pos = 12
    n = _U32.unpack_from(payload, pos)[0]
    frame_id = bytes(payload[pos + 4:pos + 4 + n]).rstrip(b'\x00').decode('utf-8')
    pos = align(pos + 4 + n)
    height, width, n_fields = struct.unpack_from('<III', payload, pos)
    pos += 12
    fields = []
    for _ in range(n_fields):
        n = _U32.unpack_from(payload, pos)[0]
        name = bytes(payload[pos + 4:pos + 4 + n]).rstrip(b'\x00').decode('utf-8')
        pos = align(pos + 4 + n)
        offset = _U32.unpack_from(payload, pos)[0]
        datatype = payload[pos + 4]
        pos = align(pos + 5)
        count = _U32.unpack_from(payload, pos)[0]
        pos += 4
        fields.append((name, offset, datatype, count))
    is_bigendian = bool(payload[pos])
    pos = align(pos + 1)
    point_step, row_step, data_length = struct.unpack_from('<III', payload, pos)
    data_start = pos + 12
    return {'sec': sec, 'nanosec': nanosec, 'frame_id': frame_id, 'height': height,
            'width': width, 'fields': fields, 'is_bigendian': is_bigendian,
            'point_step': point_step, 'row_step': row_step, 'data_start': data_start,
            'data_length': data_length, 'padding': padding,
            'total_length': data_start + data_length + 1}


def _layout_of(payload) -> _PointCloudLayout:
    info = parse_pointcloud2(payload)
    order = '>' if info['is_bigendian'] else '<'
    names, formats, offsets = [], [], []
    for name, offset, datatype, count in info['fields']:
        if datatype not in _POINTFIELD_TYPES:
            raise ValueError('PointField %s has unknown datatype %d' % (name, datatype))
        base = order + _POINTFIELD_TYPES[datatype]
        names.append(name)
        formats.append((base, (count,)) if count > 1 else base)
        offsets.append(offset)
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': info['point_step']})
    rows = info['height'] * info['width']
    if rows * info['point_step'] != info['data_length']:
        raise ValueError('PointCloud2 data has %d bytes, not %d rows x %d' % (
            info['data_length'], rows, info['point_step']))
    start = info['data_start']
    mask = np.ones(start - 12, dtype=np.uint8)
    for begin, end in info['padding']:
        mask[begin - 12:end - 12] = 0
    prefix = np.frombuffer(bytes(payload[12:start]), dtype=np.uint8) & mask
    return _PointCloudLayout(prefix=prefix, mask=mask, data_start=start,
                             data_length=info['data_length'],
                             total_length=info['total_length'], dtype=dtype, rows=rows)


OP_CHUNK_END = -1  # pseudo opcode: the records of one chunk have all been yielded


class _Scan:
    """A linear pass over an MCAP file's records, entering chunks, stopping at damage."""

    def __init__(self, path: str):
        self.path = path
        self.channel_message_counts: Dict[int, int] = {}  # from the summary, if any
        self.complete = False
        self.problem = ''
        self.bytes_read = 0
        self.file_size = 0
        self.chunks = 0

    def records(self):
        """
        Yield (opcode, memoryview of the record body); OP_CHUNK_END after each chunk.

        The file is streamed record by record through one reused buffer.
        """
        try:
            size = os.path.getsize(self.path)
            stream = open(self.path, 'rb', buffering=0)
        except OSError as error:
            raise RecordingReadError(self.path, error.strerror or str(error)) from None
        self.file_size = size
        with stream:
            if size < len(MAGIC):
                raise RecordingReadError(
                    self.path, 'file is empty or too short (%d bytes)' % size)
            if stream.read(8) != MAGIC:
                raise RecordingReadError(self.path, 'not an MCAP file (bad magic bytes)')
            self.channel_message_counts = _summary_message_counts(stream, size)
            stream.seek(8)
            yield from self._stream_records(stream, size)
        if self.problem:
            self.complete = False

    def _stream_records(self, stream, size: int):
        """Yield the records, each chunk's records followed by OP_CHUNK_END."""
        for opcode, payload in self._read_items(stream, size):
            if opcode == OP_CHUNK:
                self.chunks += 1
                yield from payload
                yield OP_CHUNK_END, None
            else:
                yield opcode, payload

    def _read_items(self, stream, size: int):
        """Yield (opcode, body) per top-level record, a chunk as its checked record list."""
        decompressor = zstandard.ZstdDecompressor()
        buffer = bytearray(1 << 16)
        head = bytearray(9)
        pos = 8
        try:
            while pos < size:
                if pos + 9 > size or stream.readinto(head) != 9:
                    self.problem = 'file ends inside a record header at byte %d' % pos
                    break
                opcode, length = _RECORD_HEAD.unpack_from(head, 0)
                end = pos + 9 + length
                if end > size:
                    self.problem = 'last record (opcode 0x%02x) cut at byte %d of %d' % (
                        opcode, size, end)
                    break
                if length > len(buffer):
                    buffer = bytearray(max(length, 2 * len(buffer)))
                body = memoryview(buffer)[:length]
                if stream.readinto(body) != length:
                    self.problem = 'file ends inside a record at byte %d' % pos
                    break
                try:
                    if opcode == OP_CHUNK:
                        records = _decompress_chunk(body, 0, length, decompressor)
                        item = (OP_CHUNK, list(_iter_records(records)))
                    elif opcode == OP_FOOTER:
                        self.complete = end + 8 <= size and stream.read(8) == MAGIC
                        pos = end + 8
                        break
                    else:
                        item = (opcode, memoryview(bytes(body)))  # the buffer is reused
                except (ValueError, struct.error, zstandard.ZstdError) as error:
                    self.problem = 'record at byte %d is corrupt (%s)' % (pos, error)
                    break
                pos = end
                yield item
        except OSError as error:
            self.problem = 'read error at byte %d (%s)' % (pos, error)
        finally:
            self.bytes_read = min(pos, size)

    def recovery(self, messages: int) -> 'Recovery':
        """Return the Recovery summary of the pass."""
        return Recovery(complete=self.complete, bytes_read=self.bytes_read,
                        file_size=self.file_size, chunks=self.chunks, messages=messages,
                        problem=self.problem or ('' if self.complete else
                                                 'no footer (recording not finished)'))


def _summary_records(stream, size: int):
    """Yield (opcode, body) of a finished file's summary section (nothing if unfinished)."""
    footer = size - 8 - 29
    if footer < 8:
        return
    stream.seek(footer)
    tail = stream.read(37)
    if tail[29:] != MAGIC or tail[0] != OP_FOOTER:
        return
    summary_start = _U64.unpack_from(tail, 9)[0]
    if not 8 < summary_start < footer:
        return
    stream.seek(summary_start)
    view = memoryview(stream.read(footer - summary_start))
    pos = 0
    while pos + 9 <= len(view):
        opcode, length = _RECORD_HEAD.unpack_from(view, pos)
        if pos + 9 + length > len(view):
            return
        yield opcode, view[pos + 9:pos + 9 + length]
        pos += 9 + length


def summary_channels(path: str) -> List[Channel]:
    """Return the channels listed in a finished file's summary ([] if none or unfinished)."""
    schemas: Dict[int, Tuple[str, str, bytes]] = {}
    channels: List[Channel] = []
    try:
        with open(path, 'rb') as stream:
            for opcode, body in _summary_records(stream, os.path.getsize(path)):
                if opcode == OP_SCHEMA:
                    schema_id, schema = _parse_schema(body)
                    schemas[schema_id] = schema
                elif opcode == OP_CHANNEL:
                    channels.append(_parse_channel(body, schemas))
    except (OSError, struct.error, ValueError, UnicodeDecodeError):
        return []
    return channels


def _summary_message_counts(stream, size: int) -> Dict[int, int]:
    """Return the per-channel message counts of a finished file's Statistics, else {}."""
    try:
        for opcode, view in _summary_records(stream, size):
            if opcode == 0x0B:  # Statistics
                body = 8 + 2 + 4 * 4 + 16
                n = _U32.unpack_from(view, body)[0]
                counts = {}
                for entry in range(body + 4, body + 4 + n, 10):
                    channel_id, count = struct.unpack_from('<HQ', view, entry)
                    counts[channel_id] = count
                return counts
    except (struct.error, OSError, IndexError):
        pass
    return {}


def _decompress_chunk(view, body: int, end: int, decompressor):
    """Return the decompressed records of a chunk record."""
    _, _, uncompressed_size, _ = _CHUNK_HEAD.unpack_from(view, body)
    compression, pos = _string(view, body + _CHUNK_HEAD.size)
    records_length = _U64.unpack_from(view, pos)[0]
    start = pos + 8
    if start + records_length > end:
        raise ValueError('chunk records overrun the chunk')
    raw = view[start:start + records_length]
    if compression == 'zstd':
        records = decompressor.decompress(raw, max_output_size=uncompressed_size)
    elif compression == '':
        records = bytes(raw)
    elif compression == 'lz4':
        import lz4.frame  # only when such a file appears
        records = lz4.frame.decompress(bytes(raw))
    else:
        raise ValueError('unknown chunk compression %r' % compression)
    if len(records) != uncompressed_size:
        raise ValueError('chunk decompressed to %d bytes, not %d' % (
            len(records), uncompressed_size))
    return memoryview(records)


def _iter_records(view):
    """Yield (opcode, body) of the records in a chunk's records section."""
    pos, n = 0, len(view)
    while pos < n:
        opcode, length = _RECORD_HEAD.unpack_from(view, pos)
        body, end = pos + 9, pos + 9 + length
        if end > n:
            raise ValueError('chunk record overruns the chunk')
        yield opcode, view[body:end]
        pos = end


def _parse_schema(view) -> Tuple[int, Tuple[str, str, bytes]]:
    schema_id = _U16.unpack_from(view, 0)[0]
    name, pos = _string(view, 2)
    encoding, pos = _string(view, pos)
    n = _U32.unpack_from(view, pos)[0]
    return schema_id, (name, encoding, bytes(view[pos + 4:pos + 4 + n]))


def _parse_channel(view, schemas) -> 'Channel':
    channel_id, schema_id = struct.unpack_from('<HH', view, 0)
    topic, pos = _string(view, 4)
    encoding, pos = _string(view, pos)
    metadata, _ = _string_map(view, pos)
    schema_name = schemas.get(schema_id, ('', '', b''))[0]
    return Channel(channel_id, topic, schema_name, encoding, metadata)


def _uniform_base(dtype: np.dtype) -> Optional[np.dtype]:
    """Return the common scalar type of a packed structured dtype, or None."""
    bases = {dtype.fields[name][0] for name in dtype.names}
    if len(bases) != 1:
        return None
    base = bases.pop()
    if base.shape or base.kind not in 'fiu':
        return None
    offsets = [dtype.fields[name][1] for name in dtype.names]
    if offsets != [i * base.itemsize for i in range(len(offsets))] or \
            dtype.itemsize != base.itemsize * len(offsets):
        return None
    return base


class Recording:
    """A recording read into memory: channels, metadata, per-topic arrays."""

    def __init__(self, path: str):
        self.path = path
        self.profile = ''
        self.library = ''
        self.schemas: Dict[int, Tuple[str, str, bytes]] = {}
        self.channels: Dict[int, Channel] = {}
        self.metadata: List[Tuple[str, Dict[str, str]]] = []
        self._data: Dict[int, _TopicData] = {}
        self._tables: Dict[str, Dict[str, np.ndarray]] = {}
        self._rows: Dict[str, Tuple[np.ndarray, Tuple[str, ...]]] = {}
        scan = _Scan(path)
        self._expected_counts = scan.channel_message_counts
        batches: Dict[int, List] = {}
        try:
            for opcode, view in scan.records():
                if self._expected_counts is not scan.channel_message_counts:
                    self._expected_counts = scan.channel_message_counts
                if opcode == OP_MESSAGE:
                    channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(view, 0)
                    batches.setdefault(channel_id, []).append((log_time, view[22:]))
                elif opcode == OP_CHUNK_END:
                    self._flush(batches)
                else:
                    self._read_record(opcode, view)
            self._flush(batches)
        except (ValueError, struct.error, UnicodeDecodeError) as error:
            scan.problem = 'undecodable data after byte %d (%s)' % (scan.bytes_read, error)
            scan.complete = False
        messages = sum(len(d.log_times) for d in self._data.values())
        self.recovery = scan.recovery(messages)
        if not self.channels:
            raise RecordingReadError(path, 'nothing recoverable (%s)' % (
                scan.problem or 'no channels'))

    def _flush(self, batches: Dict[int, List]) -> None:
        for channel_id, messages in batches.items():
            self._add_messages(channel_id, messages)
        batches.clear()

    def _read_record(self, opcode: int, view) -> None:
        if opcode == OP_HEADER:
            self.profile, pos = _string(view, 0)
            self.library, _ = _string(view, pos)
        elif opcode == OP_SCHEMA:
            schema_id, schema = _parse_schema(view)
            self.schemas[schema_id] = schema
        elif opcode == OP_CHANNEL:
            channel = _parse_channel(view, self.schemas)
            self.channels.setdefault(channel.channel_id, channel)
        elif opcode == OP_METADATA:
            name, pos = _string(view, 0)
            metadata, _ = _string_map(view, pos)
            self.metadata.append((name, metadata))

    def _add_messages(self, channel_id: int, messages: List) -> None:
        channel = self.channels.get(channel_id)
        if channel is None:
            raise ValueError('message on unknown channel %d' % channel_id)
        data = self._data.setdefault(channel_id, _TopicData())
        if channel.schema_name != POINTCLOUD2 or channel.message_encoding != 'cdr':
            for log_time, payload in messages:
                data.log_times.append(log_time)
                data.payloads.append(bytes(payload))
            return
        layout = data.layout
        if layout is None:
            layout = data.layout = _layout_of(messages[0][1])
            expected = self._expected_counts.get(channel_id, 0)
            data.data.reserve(expected * layout.data_length)
        payloads = [payload for _, payload in messages]
        data.log_times.extend(log_time for log_time, _ in messages)
        regular = np.fromiter((len(p) == layout.total_length for p in payloads), dtype=bool,
                              count=len(payloads))
        candidates = np.flatnonzero(regular)
        if len(candidates):
            # Stamp and header of every regular-sized block in one array: blocks whose
            # significant header bytes differ from the first block's are decoded alone.
            heads = np.frombuffer(b''.join([payloads[i][4:layout.data_start]
                                            for i in candidates]), dtype=np.uint8)
            heads = heads.reshape(len(candidates), layout.data_start - 4)
            regular[candidates] = ~((heads[:, 8:] & layout.mask) != layout.prefix).any(axis=1)
            stamps = np.ascontiguousarray(heads[:, :8])
            stamp_row = np.full(len(payloads), -1)
            stamp_row[candidates] = np.arange(len(candidates))
        # runs of regular blocks are batched; the others decoded one by one, in order
        edges = np.flatnonzero(np.diff(regular.astype(np.int8))) + 1
        start, stop = layout.data_start, layout.data_start + layout.data_length
        for run in np.split(np.arange(len(payloads)), edges):
            if regular[run[0]]:
                self._append_batch(data, [payloads[i][start:stop] for i in run],
                                   stamps[stamp_row[run]].tobytes(),
                                   np.full(len(run), layout.rows))
                continue
            for i in run:
                other = _layout_of(payloads[i])
                if other.dtype != layout.dtype:
                    raise ValueError('PointCloud2 fields changed within topic %s'
                                     % channel.topic)
                self._append_batch(data, [payloads[i][other.data_start:other.data_start +
                                                      other.data_length]],
                                   bytes(payloads[i][4:12]), [other.rows])

    @staticmethod
    def _append_batch(data: _TopicData, slices, stamps, rows) -> None:
        for piece in slices:
            data.data.append(piece)
        data.stamps += stamps
        data.rows.extend(rows)

    # -- access --------------------------------------------------------------------------
    @property
    def topics(self) -> List[str]:
        """Return the recorded topic names."""
        return [c.topic for c in self.channels.values()]

    def channel(self, topic: str) -> Channel:
        """Return the channel of a topic (full name, or a unique last name segment)."""
        matches = [c for c in self.channels.values() if c.topic == topic]
        if not matches:
            matches = [c for c in self.channels.values()
                       if c.topic.rsplit('/', 1)[-1] == topic.rsplit('/', 1)[-1]]
        if len(matches) != 1:
            raise KeyError("topic '%s' not in recording '%s' (topics: %s)" % (
                topic, self.path, ', '.join(self.topics)))
        return matches[0]

    def message_count(self, topic: str) -> int:
        """Return the number of messages recorded on a topic."""
        data = self._data.get(self.channel(topic).channel_id)
        return len(data.log_times) if data else 0

    def log_times_ns(self, topic: str) -> np.ndarray:
        """Return the log times (ns, sim time) of a topic's messages."""
        data = self._data.get(self.channel(topic).channel_id)
        return np.asarray(data.log_times if data else [], dtype=np.int64)

    def payloads(self, topic: str) -> List[bytes]:
        """Return the raw CDR payloads of a non-PointCloud2 topic."""
        data = self._data.get(self.channel(topic).channel_id)
        return list(data.payloads) if data else []

    def messages(self, topic: str) -> List[Tuple[int, object]]:
        """
        Return (log time ns, message) of a non-PointCloud2 topic, deserialized.

        Needs the message type installed (rclpy deserialization); a few µs per message.
        """
        from rclpy.serialization import deserialize_message
        from rotor_bearing_sim.recording.schema import message_class
        channel = self.channel(topic)
        msg_type = message_class(channel.schema_name)
        data = self._data.get(channel.channel_id)
        if data is None:
            return []
        return [(t, deserialize_message(p, msg_type))
                for t, p in zip(data.log_times, data.payloads)]

    def table(self, topic: str) -> Dict[str, np.ndarray]:
        """
        Return a PointCloud2 topic as concatenated columns (one array per field).

        Adds 'stamp_s' (the block stamp of every row, s) and, when a field 't' exists
        (seconds after the stamp), replaces 't' by the absolute time in s. A field with count
        > 1 is an (n, count) array. When all fields have one numeric type and are packed (our
        blocks), the columns are strided views of one row-major (n, C) array (no transpose).
        """
        channel = self.channel(topic)
        if channel.topic in self._tables:
            return self._tables[channel.topic]
        if channel.schema_name != POINTCLOUD2:
            raise KeyError("topic '%s' is %s, not %s" % (
                topic, channel.schema_name, POINTCLOUD2))
        data = self._data.get(channel.channel_id)
        if data is None or data.layout is None or not data.rows:
            return {}
        dtype = data.layout.dtype
        uniform = _uniform_base(dtype)
        out = {}
        if uniform is not None:
            # Packed columns of one type: the rows as read, columns are views into them.
            rows = data.data.view().view(uniform).reshape(-1, len(dtype.names))
            if not uniform.isnative:
                rows = rows.astype(uniform.newbyteorder('='))
            for i, name in enumerate(dtype.names):
                out[name] = rows[:, i]
            self._rows[channel.topic] = (rows, dtype.names)
        else:
            table = data.data.view().view(dtype)
            for name in dtype.names:
                sub = dtype.fields[name][0]
                out[name] = table[name].astype(sub.base.newbyteorder('='))
        stamp = np.frombuffer(data.stamps, dtype=[('sec', '<i4'), ('nsec', '<u4')])
        stamps_s = (stamp['sec'].astype(np.int64) * 1_000_000_000 + stamp['nsec']) * 1e-9
        out['stamp_s'] = np.repeat(stamps_s, np.asarray(data.rows, dtype=np.int64))
        if 't' in out:
            out['t'] += out['stamp_s']
        self._tables[channel.topic] = out
        return out

    def _find_topic(self, fields) -> str:
        for c in self.channels.values():
            data = self._data.get(c.channel_id)
            if data is not None and data.layout is not None and all(
                    f in data.layout.dtype.names for f in fields):
                return c.topic
        raise KeyError("no PointCloud2 topic with fields %s in '%s'" % (
            ', '.join(fields), self.path))

    def vibration(self, topic: Optional[str] = None) -> Dict[str, np.ndarray]:
        """Return the vibration blocks: t (absolute, s), x, y (m), vx, vy (m/s), ax, ay."""
        table = self.table(topic or self._find_topic(VIBRATION_FIELDS))
        return {name: table[name] for name in VIBRATION_FIELDS}

    def contact_forces(self, topic: Optional[str] = None) -> Dict[str, np.ndarray]:
        """
        Return the contact-force blocks: t (absolute, s) and per-roller (n, Nb) arrays.

        Fields named like 'q_in_0', 'q_in_1'... (or one field with count Nb) are grouped into
        one (n, Nb) array under their common prefix ('q_in').
        """
        if topic is None:
            candidates = [c.topic for c in self.channels.values()
                          if c.schema_name == POINTCLOUD2 and 'force' in c.topic]
            if len(candidates) != 1:
                raise KeyError("no single contact-force topic in '%s' (topics: %s)" % (
                    self.path, ', '.join(self.topics)))
            topic = candidates[0]
        table = self.table(topic)
        out: Dict[str, np.ndarray] = {}
        groups: Dict[str, List[Tuple[int, np.ndarray]]] = {}
        for name, values in table.items():
            match = _ROLLER_FIELD_RE.match(name)
            if match and values.ndim == 1 and match.group(1):
                groups.setdefault(match.group(1), []).append((int(match.group(2)), values))
            else:
                out[name] = values
        rows, names = self._rows.get(self.channel(topic).topic, (None, ()))
        for prefix, columns in groups.items():
            columns.sort(key=lambda item: item[0])
            wanted = ['%s_%d' % (prefix, i) for i, _ in columns]
            first = names.index(wanted[0]) if wanted[0] in names else -1
            if first >= 0 and tuple(names[first:first + len(wanted)]) == tuple(wanted):
                out[prefix] = rows[:, first:first + len(wanted)]  # a view, no copy
            else:
                out[prefix] = np.stack([c for _, c in columns], axis=1)
        return out

    def _run_records(self) -> List[Dict[str, str]]:
        return [m for name, m in self.metadata if name == RUN_METADATA_NAME]

    @property
    def parameters(self) -> Dict:
        """Return the run's parameter set (SI) from the latest run metadata record."""
        records = self._run_records()
        return json.loads(records[-1].get('parameters', '{}')) if records else {}

    @property
    def package_version(self) -> str:
        """Return the version of the package that wrote the file ('' if unknown)."""
        records = self._run_records()
        return records[-1].get('package_version', '') if records else ''

    @property
    def commands(self) -> List[Dict]:
        """
        Return the command history: dicts with topic, sim_time_ns, value.

        From the final run record; for an unfinished file, rebuilt from the recorded
        '*_cmd' topics (std_msgs/Float64).
        """
        records = [r for r in self._run_records() if r.get('complete') == 'true']
        if records:
            return json.loads(records[-1].get('command_history', '[]'))
        history = []
        for channel in self.channels.values():
            if not channel.topic.endswith('_cmd') or channel.schema_name != FLOAT64_MSG:
                continue
            data = self._data.get(channel.channel_id)
            for log_time, payload in zip(data.log_times if data else [],
                                         data.payloads if data else []):
                history.append({'topic': channel.topic, 'sim_time_ns': int(log_time),
                                'value': struct.unpack_from('<d', payload, 4)[0]})
        history.sort(key=lambda c: c['sim_time_ns'])
        return history


class MessageStream:
    """
    Iterate the raw messages of any MCAP file in log-time order within each chunk.

    Yields (Channel, log_time_ns, publish_time_ns, payload bytes); reads an unfinished file
    up to its last complete chunk. ``schemas``, ``channels`` and ``recovery()`` describe what
    was read so far.
    """

    def __init__(self, path: str, topics: Optional[List[str]] = None):
        self.path = os.fspath(path)
        self.topics = set(topics) if topics else None
        self.schemas: Dict[int, Tuple[str, str, bytes]] = {}
        self.channels: Dict[int, Channel] = {}
        self.messages = 0
        self._scan = _Scan(self.path)

    def __iter__(self):
        """Yield the messages."""
        pending = []
        for opcode, view in self._scan.records():
            if opcode == OP_MESSAGE:
                channel_id, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(view, 0)
                channel = self.channels.get(channel_id)
                if channel is None:
                    continue  # no channel record readable for it: cannot be played
                if self.topics is None or channel.topic in self.topics:
                    pending.append((log_time, len(pending), channel, publish_time,
                                    bytes(view[22:])))
            elif opcode == OP_CHUNK_END:
                pending.sort(key=lambda m: (m[0], m[1]))
                for log_time, _, channel, publish_time, payload in pending:
                    self.messages += 1
                    yield channel, log_time, publish_time, payload
                pending = []
            elif opcode == OP_SCHEMA:
                schema_id, schema = _parse_schema(view)
                self.schemas[schema_id] = schema
            elif opcode == OP_CHANNEL:
                channel = _parse_channel(view, self.schemas)
                self.channels.setdefault(channel.channel_id, channel)
        for log_time, _, channel, publish_time, payload in sorted(
                pending, key=lambda m: (m[0], m[1])):
            self.messages += 1
            yield channel, log_time, publish_time, payload

    def recovery(self) -> Recovery:
        """Return how much of the file the pass has read."""
        return self._scan.recovery(self.messages)


class UnfinishedRecordingWarning(UserWarning):
    """A recording was read up to its last complete chunk (killed or cut)."""


def open_recording(path: str, warn: bool = True) -> Recording:
    """
    Open and read a recording; raises RecordingReadError (naming the file) on failure.

    An unfinished file is read up to its last complete chunk; with ``warn`` an
    UnfinishedRecordingWarning says how much was recovered (also in ``recovery``).
    """
    recording = Recording(os.fspath(path))
    if warn and not recording.recovery.complete:
        warnings.warn('%s: %s' % (recording.path, recording.recovery.describe()),
                      UnfinishedRecordingWarning, stacklevel=2)
    return recording
