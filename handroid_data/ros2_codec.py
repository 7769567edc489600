"""CDR encoding and decoding of ROS 2 messages through mcap-ros2-support.

The encoders are the ones ``mcap_ros2.writer.Writer`` builds internally (``serialize_dynamic``);
they are used directly because the episode writer drives ``mcap.writer.Writer`` itself, to
close chunks on a time basis. Decoders come from the public ``mcap_ros2.decoder.DecoderFactory``.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

from mcap.records import Schema
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from handroid_data.topics import MessageSchema

Encoder = Callable[[Any], bytes]
Decoder = Callable[[bytes], SimpleNamespace]


class Ros2Codec:
    """Caches one CDR encoder and one decoder per (schema name, schema text)."""

    def __init__(self) -> None:
        self._encoders: dict[tuple[str, str], Encoder] = {}
        self._decoders: dict[tuple[str, str], Decoder] = {}
        self._factory = DecoderFactory()
        self._next_id = 1

    def encoder(self, schema: MessageSchema) -> Encoder:
        """Encoder turning a dict shaped like the message into CDR bytes."""
        key = (schema.name, schema.text)
        enc = self._encoders.get(key)
        if enc is None:
            enc = serialize_dynamic(schema.name, schema.text)[schema.name]
            self._encoders[key] = enc
        return enc

    def decoder(self, name: str, text: str) -> Decoder:
        """Decoder turning CDR bytes into a namespace with the message's fields.

        Raises ``ValueError`` (or an ``McapError``) when the schema text cannot be parsed.
        """
        key = (name, text)
        dec = self._decoders.get(key)
        if dec is None:
            record = Schema(id=self._next_id, name=name, encoding="ros2msg", data=text.encode())
            self._next_id += 1
            dec = self._factory.decoder_for("cdr", record)
            if dec is None:
                raise ValueError(f"no ROS 2 decoder for schema {name!r}")
            self._decoders[key] = dec
        return dec
