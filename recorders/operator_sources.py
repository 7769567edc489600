"""Opening an operator hand source from its command-line form (``handroid record --source``).

``avp:HOST[:PORT]`` streams Apple Vision Pro hand tracking (:mod:`recorders.avp_source`; the
port defaults to :data:`~recorders.avp_protocol.DEFAULT_PORT`), ``replay:PATH`` replays a
recorded keypoint file (:mod:`recorders.replay_source`) and ``synthetic[:SCRIPT]`` runs the
scripted operator (:mod:`recorders.synthetic_source`, script ``open_close`` by default). The
factory lives apart from :mod:`recorders.operator_frame` so the sources import the frame types
and nothing imports back. Each source module is imported only when its kind is asked for (a
replay needs no gRPC).
"""

from __future__ import annotations

from recorders.operator_frame import HandSource, SourceError


def open_source(text: str, seed: int = 0) -> HandSource:
    """Open a source from its command-line form: ``avp:HOST[:PORT]``, ``replay:PATH`` or
    ``synthetic[:SCRIPT]``.

    Args:
        text: the source's command-line form.
        seed: seed of the synthetic operator's tracking noise (ignored by the other kinds).

    Raises:
        SourceError: ``text`` names no known kind, or lacks the host or path its kind needs.
    """
    kind, _, arg = text.partition(":")
    if kind == "avp":
        from recorders.avp_protocol import DEFAULT_PORT
        from recorders.avp_source import AvpSource

        host, _, port = arg.partition(":")
        if not host:
            raise SourceError(f"source {text!r}: expected avp:HOST[:PORT]")
        return AvpSource(host, int(port) if port else DEFAULT_PORT)
    if kind == "replay":
        from recorders.replay_source import ReplaySource

        if not arg:
            raise SourceError(f"source {text!r}: expected replay:PATH")
        return ReplaySource(arg)
    if kind == "synthetic":
        from recorders.synthetic_source import SyntheticOperator

        return SyntheticOperator(script=arg or "open_close", seed=seed)
    raise SourceError(f"source {text!r}: expected avp:HOST[:PORT], replay:PATH or synthetic[:SCRIPT]")
