"""The I/O half of the episode writer: a background thread that encodes messages, writes them
into zstd-compressed MCAP chunks, and closes a chunk on a time basis.

Crash safety rests on three rules:

* A chunk is closed (compressed, written, followed by its message indexes, and the file flushed
  to the OS) once it spans ``chunk_interval_s`` of log time, and also once it has been open
  that long in wall-clock time, so a killed process loses only the chunk in progress.
* Every schema and channel is also written as a standalone data-section record before the
  first chunk that uses it, so each chunk can be decoded on its own even when an earlier one
  is lost (mcap's writer otherwise puts them only inside the first chunk that needs them).
* The metadata record goes right after the header, before any message.

The control thread only appends to a queue; everything here runs on the sink's thread.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

import handroid_data
from handroid_data.ros2_codec import Ros2Codec
from handroid_data.topics import METADATA_NAME, MessageSchema

Builder = Callable[..., Any]
"""Makes the message from ``(t_ns, *args)``: a dict for CDR topics, bytes for JSON topics."""
_STOP = object()
_LIBRARY = f"handroid-data/{handroid_data.__version__} {LIBRARY_IDENTIFIER}"


class McapSink:
    """Writes ``(topic, t_ns, args)`` items to ``stream`` from a background thread.

    ``register(topic, schema, builder)`` must precede the first ``put`` on a topic (the
    writer does both on the control thread). ``error`` holds the exception that stopped the
    thread, if any; ``put`` then refuses new items.
    """

    def __init__(
        self,
        stream: IO[bytes],
        metadata: dict[str, str],
        chunk_interval_s: float = 0.25,
        fsync: bool = False,
    ) -> None:
        self._stream = stream
        self._writer = Writer(stream, chunk_size=64 * 1024 * 1024, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=_LIBRARY)
        self._writer.add_metadata(METADATA_NAME, metadata)
        stream.flush()
        self._interval_ns = int(round(chunk_interval_s * 1e9))
        self._interval_s = chunk_interval_s
        self._fsync = fsync
        self._codec = Ros2Codec()
        self._topics: dict[str, tuple[MessageSchema, Builder]] = {}
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, tuple[int, Callable[[Any], bytes] | None]] = {}
        self._sequence: dict[int, int] = {}
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._chunk_min_ns: int | None = None
        self._chunk_opened = 0.0
        self.error: BaseException | None = None
        self.chunks_written = 0
        self._thread = threading.Thread(target=self._run, name="handroid-mcap-sink", daemon=True)
        self._thread.start()

    def register(self, topic: str, schema: MessageSchema, builder: Builder) -> None:
        """Declare ``topic``'s schema and the builder that makes its messages from ``(t_ns, *args)``."""
        self._topics[topic] = (schema, builder)

    def put(self, topic: str, t_ns: int, args: tuple[Any, ...]) -> None:
        """Queue one message on ``topic`` at ``t_ns`` (ns), built from ``args`` by the background
        thread; returns at once."""
        self._queue.put((topic, t_ns, args))

    @property
    def backlog(self) -> int:
        """Items queued but not yet written."""
        return self._queue.qsize()

    def close(self) -> None:
        """Write everything queued, close the last chunk and write the summary and footer."""
        self._queue.put(_STOP)
        self._thread.join()
        try:
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        except BaseException as e:  # the summary is lost, the chunks stay recoverable
            self.error = self.error or e

    # --- background thread --------------------------------------------------------------

    def _run(self) -> None:
        try:
            while True:
                timeout = None
                if self._chunk_min_ns is not None:
                    timeout = max(0.0, self._chunk_opened + self._interval_s - time.monotonic())
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    self._close_chunk()  # open too long in wall-clock time
                    continue
                if item is _STOP:
                    self._close_chunk()
                    return
                self._write(*item)
                time.sleep(0)  # hand the GIL back so the control thread never waits long
        except BaseException as e:
            self.error = e
            self._close_chunk_after_error()

    def _write(self, topic: str, t_ns: int, args: tuple[Any, ...]) -> None:
        if self._chunk_min_ns is not None and t_ns - self._chunk_min_ns >= self._interval_ns:
            self._close_chunk()
        channel_id, encode = self._channel(topic)
        message = self._topics[topic][1](t_ns, *args)
        data = message if encode is None else encode(message)
        seq = self._sequence[channel_id] = self._sequence[channel_id] + 1
        self._writer.add_message(
            channel_id=channel_id, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq
        )
        if self._chunk_min_ns is None:
            self._chunk_min_ns = t_ns
            self._chunk_opened = time.monotonic()
        else:
            self._chunk_min_ns = min(self._chunk_min_ns, t_ns)

    def _channel(self, topic: str) -> tuple[int, Callable[[Any], bytes] | None]:
        found = self._channels.get(topic)
        if found is not None:
            return found
        schema, _ = self._topics[topic]
        rb = RecordBuilder()
        schema_id = self._schema_ids.get(schema.name)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema.name, schema.encoding, schema.data)
            self._schema_ids[schema.name] = schema_id
            Schema(id=schema_id, name=schema.name, encoding=schema.encoding, data=schema.data).write(rb)
        channel_id = self._writer.register_channel(topic, schema.message_encoding, schema_id)
        Channel(
            id=channel_id,
            topic=topic,
            message_encoding=schema.message_encoding,
            metadata={},
            schema_id=schema_id,
        ).write(rb)
        # The writer keeps these two only in its open chunk; the copies written here, between
        # chunks, keep later chunks decodable if that chunk is lost.
        self._stream.write(rb.end())
        encode = self._codec.encoder(schema) if schema.message_encoding == "cdr" else None
        self._sequence[channel_id] = 0
        self._channels[topic] = (channel_id, encode)
        return channel_id, encode

    def _close_chunk(self) -> None:
        if self._chunk_min_ns is None:
            return
        self._writer.flush()  # finishes the chunk and its message indexes, flushes to the OS
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._chunk_min_ns = None
        self.chunks_written += 1

    def _close_chunk_after_error(self) -> None:
        try:
            self._close_chunk()
        except BaseException:
            pass
