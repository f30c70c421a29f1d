"""Writing rosbag2-compatible, chunked, compressed MCAP files (:class:`BagWriter`)."""

from __future__ import annotations

import base64
import json
import os
from pathlib import Path

from mcap.well_known import SchemaEncoding
from mcap.writer import CompressionType, Writer

from ros_common.bag.chunks import _DEFINITION
from ros_common.bag.definitions import message_definition
from ros_common.bag.errors import BagError
from ros_common.bag.qos import TopicQos

#: Chunk size of the recorder [bytes] (uncompressed records; a chunk ends with the message
#: that passes it). With the recorder's time-based flush this bounds what a killed recorder
#: loses.
DEFAULT_CHUNK_BYTES = 256 * 1024


class _FlushingFile:
    """A binary file that hands every write to the operating system at once: the MCAP writer
    writes whole chunks, so a killed process leaves every complete chunk on disk."""

    def __init__(self, path):
        self._f = open(path, 'wb')  # noqa: SIM115 - closed by close()

    def write(self, data) -> int:
        n = self._f.write(data)
        self._f.flush()
        return n

    def flush(self):
        self._f.flush()

    def tell(self) -> int:
        return self._f.tell()

    def close(self):
        self._f.close()

    @property
    def closed(self) -> bool:
        return self._f.closed


class BagWriter:
    """Writes raw CDR messages into a rosbag2-compatible, chunked, zstd-compressed MCAP file.

    Data reach the operating system chunk by chunk (and at every :meth:`flush`), so a writer
    that is killed leaves every complete chunk readable (see :func:`recover`). Every failure to
    write (a missing directory, no permission, a full disk) raises :class:`BagError`; after
    one, the writer refuses further messages.
    """

    def __init__(self, path: str | os.PathLike[str], chunk_size: int = DEFAULT_CHUNK_BYTES,
                 compression: str = 'zstd', library: str = 'ros_common.bag'):
        self.path = Path(path)
        self.failed: str | None = None
        codec = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE}[compression]
        try:
            self._file = _FlushingFile(self.path)
        except OSError as exc:
            raise BagError(f'{self.path}: cannot write ({exc.strerror or exc})') from None
        # mcap annotates the output as IO[Any], but it only calls write, tell and flush.
        self._writer = Writer(self._file, chunk_size=chunk_size,  # type: ignore[arg-type]
                              compression=codec)
        self._schemas: dict[tuple, int] = {}
        self.channels: dict[str, int] = {}
        self.written: dict[str, int] = {}
        self._topics: dict[int, str] = {}
        self._sequence = 0
        self._guard(self._writer.start, profile='ros2', library=library)

    def _guard(self, call, *args, **kwargs):
        if self.failed:
            raise BagError(self.failed)
        try:
            return call(*args, **kwargs)
        except OSError as exc:
            self.failed = f'{self.path}: cannot write ({exc.strerror or exc})'
            self._close_quietly()
            raise BagError(self.failed) from None

    def add_topic(self, topic: str, type_name: str, qos: TopicQos) -> int:
        """Register ``topic`` of ``type_name`` (an allowed ``pkg/msg/Type``); its channel id."""
        return self.add_channel(topic, 'cdr', type_name, SchemaEncoding.ROS2,
                                message_definition(type_name).encode(),
                                {'offered_qos_profiles': qos.to_yaml()})

    def add_channel(self, topic: str, message_encoding: str, schema_name: str,
                    schema_encoding: str, schema_data: bytes, metadata: dict) -> int:
        """Register a channel as it is (what :func:`recover` copies); its channel id."""
        key = (schema_name, schema_encoding, bytes(schema_data))
        if schema_name and key not in self._schemas:
            self._schemas[key] = self._guard(self._writer.register_schema, schema_name,
                                             schema_encoding, bytes(schema_data))
        schema_id = self._schemas.get(key, 0)
        channel = self._guard(self._writer.register_channel, topic, message_encoding,
                              schema_id, dict(metadata))
        # The definition again, outside the chunks: it survives a damaged chunk.
        self._guard(self._writer.add_metadata, _DEFINITION, {
            'id': str(channel), 'topic': topic, 'message_encoding': message_encoding,
            'schema_id': str(schema_id), 'schema_name': schema_name,
            'schema_encoding': schema_encoding,
            'schema_data': base64.b64encode(bytes(schema_data)).decode('ascii'),
            'metadata': json.dumps(dict(metadata))})
        self.channels[topic] = channel
        self._topics[channel] = topic
        self.written.setdefault(topic, 0)
        return channel

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        self._sequence += 1
        self.write_channel(self.channels[topic], data, log_time_ns,
                           publish_time_ns or log_time_ns, self._sequence)

    def write_channel(self, channel_id: int, data: bytes, log_time_ns: int,
                      publish_time_ns: int, sequence: int = 0) -> None:
        self._guard(self._writer.add_message, channel_id=channel_id, log_time=log_time_ns,
                    data=bytes(data), sequence=sequence, publish_time=publish_time_ns)
        self.written[self._topics[channel_id]] += 1

    def flush(self) -> None:
        """End the chunk in progress (if it holds messages) and hand it to the system."""
        self._guard(self._writer.flush)

    def close(self) -> None:
        """Write the summary and close; raises :class:`BagError` if that fails."""
        if self.failed or self._file.closed:
            self._close_quietly()
            return
        self._guard(self._writer.finish)
        self._guard(self._file.close)

    def _close_quietly(self):
        try:
            self._file.close()
        except OSError:
            pass  # what failed was reported already; the buffer cannot reach the disk
