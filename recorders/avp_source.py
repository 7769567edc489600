"""Apple Vision Pro hand tracking through the VisionProTeleop app's gRPC stream.

A thin client: one background thread keeps a ``StreamHandUpdates`` stream open to
``HOST:PORT`` (12345 by default), converts each update of the chosen hand into an
:class:`OperatorFrame` (see :mod:`recorders.avp_protocol` for the frames and the 25 -> 21
joint mapping) and keeps the newest. A dropped or refused connection is retried every
``retry_s`` seconds; meanwhile :attr:`connected` is False and the teleop loop holds the
robot. Frame times are seconds since :meth:`start` on this computer's monotonic clock.
"""

from __future__ import annotations

import threading
import time

import grpc

from recorders.avp_protocol import METHOD, HandUpdate, hand_from_message
from recorders.operator_frame import HandSource, OperatorFrame, SourceError, checked_frame


class AvpSource(HandSource):
    """Hand frames from an Apple Vision Pro (the module docstring).

    Args:
        host: the Vision Pro's address.
        port: the VisionProTeleop gRPC port.
        side: the hand to follow, ``"right"`` or ``"left"``.
        retry_s: wait between connection attempts, s.
        connect_timeout: how long :meth:`start` waits for the first frame, s.
    """

    def __init__(
        self,
        host: str,
        port: int = 12345,
        side: str = "right",
        retry_s: float = 0.5,
        connect_timeout: float = 5.0,
    ):
        if side not in ("right", "left"):
            raise SourceError(f"avp:{host}:{port}: side: expected 'right' or 'left', got {side!r}")
        self.address = f"{host}:{port}"
        self.side, self.retry_s, self.connect_timeout = side, retry_s, connect_timeout
        self.frames_received = 0
        self.disconnects = 0
        self._latest: OperatorFrame | None = None
        self._connected = False
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._call = None

    def start(self) -> None:
        """Connect (waiting up to ``connect_timeout`` s for the first frame) and stream.

        Raises :class:`SourceError` naming the address when nothing arrives in time.
        """
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=f"avp {self.address}", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + self.connect_timeout
        while time.monotonic() < deadline and self._latest is None:
            time.sleep(0.01)
        if self._latest is None:
            self.close()
            raise SourceError(
                f"avp:{self.address}: no hand-tracking stream within {self.connect_timeout:g} s; expected "
                "the VisionProTeleop app streaming on that address (same network, app started)"
            )

    def _run(self) -> None:
        while not self._stop.is_set():
            channel = grpc.insecure_channel(self.address)
            try:
                stream = channel.unary_stream(
                    METHOD,
                    request_serializer=HandUpdate.SerializeToString,
                    response_deserializer=HandUpdate.FromString,
                )
                self._call = stream(HandUpdate())
                for update in self._call:
                    self._connected = True
                    self._store(update)
                    if self._stop.is_set():
                        break
            except grpc.RpcError:
                pass
            finally:
                channel.close()
                if self._connected:
                    self.disconnects += 1
                self._connected = False
            self._stop.wait(self.retry_s)

    def _store(self, update) -> None:
        hand = update.right_hand if self.side == "right" else update.left_hand
        keypoints, wrist, valid = hand_from_message(hand)
        frame = checked_frame(time.monotonic() - self._t0, keypoints, wrist, valid, f"avp:{self.address}")
        with self._lock:
            self._latest = frame
            self.frames_received += 1

    def poll(self, now: float) -> OperatorFrame | None:
        """The newest frame received (``None`` before the first); ``now`` is not needed, the
        stream is live."""
        with self._lock:
            return self._latest

    @property
    def connected(self) -> bool:
        """Whether the gRPC stream to the Vision Pro is up now."""
        return self._connected

    def close(self) -> None:
        """Stop the stream thread: cancel the gRPC call and wait up to 2 s for the thread."""
        self._stop.set()
        if self._call is not None:
            self._call.cancel()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
