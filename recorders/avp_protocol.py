"""The gRPC protocol of the VisionProTeleop ("Tracking Streamer") Vision Pro app, without codegen.

Service ``handtracking.HandTrackingService``, method ``StreamHandUpdates`` (unary request,
server stream), port 12345. Messages (``handtracking.proto`` of the app):

    Matrix4x4 { float m00 = 1; ... float m33 = 16; }          row-major 4x4
    Skeleton  { repeated Matrix4x4 jointMatrices = 1; }         25 joints (newer apps: 27)
    Hand      { Matrix4x4 wristMatrix = 1; Skeleton skeleton = 2; }
    HandUpdate{ Hand left_hand = 1; Hand right_hand = 2; Matrix4x4 Head = 3; }

The message classes are built at import time from a descriptor, so no generated code or
``grpcio-tools`` is needed. Frames, as the app sends them: ``wristMatrix`` is the wrist pose in
visionOS's world (ARKit: y up, z toward the user); each skeleton matrix is a joint pose in the
wrist frame. Joint order: 0 wrist; 1-4 thumb knuckle, intermediate base, intermediate tip, tip;
5-9 index metacarpal, knuckle, intermediate base, intermediate tip, tip; 10-14 middle;
15-19 ring; 20-24 little. MANO keypoints take every joint but the four metacarpals.

:class:`FakeVisionPro` is a loopback server speaking the same protocol, for tests and for
trying the teleop pipeline without a headset.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from concurrent import futures

import grpc
import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SERVICE = "handtracking.HandTrackingService"
METHOD = f"/{SERVICE}/StreamHandUpdates"
DEFAULT_PORT = 12345
AVP_TO_MANO = (0, 1, 2, 3, 4, 6, 7, 8, 9, 11, 12, 13, 14, 16, 17, 18, 19, 21, 22, 23, 24)
"""For each MANO keypoint, the index of the Vision Pro skeleton joint it is read from."""
YUP_TO_ZUP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""visionOS world (x right, y up, z toward the user) -> x right, y forward, z up."""
ZUP_TO_OPERATOR = np.array([[0.0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
"""x right, y forward, z up -> the project's operator world (x forward, y left, z up)."""
AVP_WORLD_TO_OPERATOR = ZUP_TO_OPERATOR @ YUP_TO_ZUP


def _messages():
    f = descriptor_pb2.FileDescriptorProto(
        name="handroid_handtracking.proto", package="handtracking", syntax="proto3"
    )
    T = descriptor_pb2.FieldDescriptorProto
    m = f.message_type.add(name="Matrix4x4")
    for k in range(16):
        m.field.add(name=f"m{k // 4}{k % 4}", number=k + 1, type=T.TYPE_FLOAT, label=T.LABEL_OPTIONAL)
    s = f.message_type.add(name="Skeleton")
    s.field.add(
        name="jointMatrices",
        number=1,
        type=T.TYPE_MESSAGE,
        label=T.LABEL_REPEATED,
        type_name=".handtracking.Matrix4x4",
    )
    h = f.message_type.add(name="Hand")
    h.field.add(
        name="wristMatrix",
        number=1,
        type=T.TYPE_MESSAGE,
        label=T.LABEL_OPTIONAL,
        type_name=".handtracking.Matrix4x4",
    )
    h.field.add(
        name="skeleton",
        number=2,
        type=T.TYPE_MESSAGE,
        label=T.LABEL_OPTIONAL,
        type_name=".handtracking.Skeleton",
    )
    u = f.message_type.add(name="HandUpdate")
    for name, number, kind in (("left_hand", 1, "Hand"), ("right_hand", 2, "Hand"), ("Head", 3, "Matrix4x4")):
        u.field.add(
            name=name,
            number=number,
            type=T.TYPE_MESSAGE,
            label=T.LABEL_OPTIONAL,
            type_name=f".handtracking.{kind}",
        )
    pool = descriptor_pool.DescriptorPool()
    pool.Add(f)
    return tuple(
        message_factory.GetMessageClass(pool.FindMessageTypeByName(f"handtracking.{n}"))
        for n in ("Matrix4x4", "HandUpdate")
    )


Matrix4x4, HandUpdate = _messages()


def matrix_to_numpy(msg) -> np.ndarray:
    """A ``Matrix4x4`` message as a (4, 4) float array."""
    return np.array([getattr(msg, f"m{r}{c}") for r in range(4) for c in range(4)], dtype=np.float64).reshape(
        4, 4
    )


def fill_matrix(msg, mat: np.ndarray) -> None:
    """Set the 16 ``m<row><col>`` fields of a protobuf matrix message from ``mat``.

    Args:
        msg: the protobuf ``Matrix4x4`` message, written in place.
        mat: (4, 4) the matrix (a pose: m for the translation).
    """
    for r in range(4):
        for c in range(4):
            setattr(msg, f"m{r}{c}", float(mat[r, c]))


def hand_from_message(hand) -> tuple[np.ndarray, np.ndarray, bool]:
    """(keypoints (21, 3) in the wrist frame, wrist (4, 4) in the operator world, valid)."""
    joints = hand.skeleton.jointMatrices
    if len(joints) < 25:
        return np.zeros((21, 3)), np.eye(4), False
    keypoints = np.array(
        [[joints[k].m03, joints[k].m13, joints[k].m23] for k in AVP_TO_MANO], dtype=np.float64
    )
    wrist = AVP_WORLD_TO_OPERATOR @ matrix_to_numpy(hand.wristMatrix)
    # An untracked hand arrives as zeros: no extent, or a singular wrist rotation.
    valid = bool(np.ptp(keypoints, axis=0).max() > 0.005 and abs(np.linalg.det(wrist[:3, :3])) > 0.5)
    return keypoints, wrist, valid


def make_update(keypoints: np.ndarray, wrist_operator: np.ndarray, side: str = "right"):
    """A ``HandUpdate`` whose ``side`` hand carries these MANO keypoints (wrist frame) and
    wrist pose (operator world); the inverse of :func:`hand_from_message` (metacarpals are
    placed halfway between the wrist and the knuckles)."""
    update = HandUpdate()
    hand = update.right_hand if side == "right" else update.left_hand
    fill_matrix(hand.wristMatrix, np.linalg.inv(AVP_WORLD_TO_OPERATOR) @ wrist_operator)
    skeleton = np.zeros((25, 3))
    for mano, avp in enumerate(AVP_TO_MANO):
        skeleton[avp] = keypoints[mano]
    for metacarpal, knuckle in ((5, 6), (10, 11), (15, 16), (20, 21)):
        skeleton[metacarpal] = 0.5 * skeleton[knuckle]
    for p in skeleton:
        joint = np.eye(4)
        joint[:3, 3] = p
        fill_matrix(hand.skeleton.jointMatrices.add(), joint)
    fill_matrix(update.Head, np.eye(4))
    return update


class FakeVisionPro:
    """A loopback Vision Pro: streams ``frame(t)`` (a ``HandUpdate``) at ``rate`` Hz to each client.

    ``drop_after`` (s) ends every stream with UNAVAILABLE after that long, like a headset that
    loses Wi-Fi; the client's next connection starts a new stream.
    """

    def __init__(
        self,
        frame: Callable[[float], object],
        rate: float = 90.0,
        port: int = 0,
        drop_after: float | None = None,
    ):
        self.frame, self.rate, self.drop_after = frame, rate, drop_after
        self.streams_started = 0
        self._stop = threading.Event()
        self._server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
        handler = grpc.method_handlers_generic_handler(
            SERVICE,
            {
                "StreamHandUpdates": grpc.unary_stream_rpc_method_handler(
                    self._stream,
                    request_deserializer=HandUpdate.FromString,
                    response_serializer=HandUpdate.SerializeToString,
                )
            },
        )
        self._server.add_generic_rpc_handlers((handler,))
        self.port = self._server.add_insecure_port(f"127.0.0.1:{port}")

    def _stream(self, request, context) -> Iterator:
        self.streams_started += 1
        start = time.monotonic()
        k = 0
        while not self._stop.is_set() and context.is_active():
            t = time.monotonic() - start
            if self.drop_after is not None and t > self.drop_after:
                context.abort(grpc.StatusCode.UNAVAILABLE, "fake Vision Pro: connection dropped")
            yield self.frame(t)
            k += 1
            time.sleep(max(0.0, start + k / self.rate - time.monotonic()))

    def __enter__(self) -> FakeVisionPro:
        self._server.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._server.stop(grace=0.2)
