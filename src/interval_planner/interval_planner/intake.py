"""How the planner node takes a message in (no ROS here): decode it within the size limit,
refuse a grid on what it declares before any array is decoded, verify its origin, convert
it; and, for a refused request, say whether it may be answered.

With ``trusted_keys``, a refused request whose sender cannot be proven is not answered (it is
reported instead): anyone could otherwise make the planner sign an error result for a
victim's request id.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from interval_planner import desk
from interval_planner.scheduler import Limits
from msgs_json import MessageError, decode
from msgs_json.trust import EARLIER, TrustError
from wind_ingest.wire import declared_size_problem

__all__ = ['Intake', 'Refusal']

REQUEST_TOPIC = '/plan/request'


class _Trust(Protocol):  # ros_common.trust.NodeTrust, as far as the intake uses it
    verifier: Any

    def verify(self, text: str, doc: dict) -> Any: ...

    def check(self, text: str, doc: dict) -> tuple[Any, Any]: ...


class _Seen(Protocol):  # the desk's record of requests taken
    def known(self, request_id: str, stamp_ns: int) -> bool: ...


@dataclass(frozen=True)
class Refusal:
    """Why a message was refused, and for a request whose id can be read, whether its sender
    is proven (then it is answered with an error result)."""

    error: MessageError
    request_id: str | None = None
    answer: bool = False


class Intake:
    """The planner node's gate for /wind/intervals, /wind/ensemble and /plan/request."""

    def __init__(self, trust: _Trust, limits: Limits, seen: _Seen):
        self.trust, self.limits, self.seen = trust, limits, seen

    def take(self, text: str, schema: str, topic: str, convert: Callable[[dict], Any],
             max_bytes: int) -> tuple[Any, Refusal | None]:
        """``(model, None)``, or ``(None, refusal)``; it never raises (no input may end the
        node)."""
        verified = False
        try:
            doc = decode(text, schema, max_bytes)
            if topic != REQUEST_TOPIC:  # a grid refused on what it declares: none decoded
                problem = declared_size_problem(doc, self.limits.max_members,
                                                self.limits.max_wind_nodes)
                if problem is not None:
                    raise MessageError(problem)
            self.verify(topic, text, doc)  # TrustError (a MessageError) if refused
            verified = True
            return convert(doc), None
        except MessageError as exc:
            error = exc
        except Exception as exc:  # noqa: BLE001 - no input may end the node
            error = MessageError(f'cannot be read ({type(exc).__name__}: {exc})')
        request_id = desk.readable_request_id(text) if topic == REQUEST_TOPIC else None
        answer = request_id is not None and (verified or self._proven(text, error))
        return None, Refusal(error, request_id, answer)

    def _proven(self, text: str, error: Exception) -> bool:
        """Whether a refused request's sender is proven: no keyring (nothing is), or a text
        that did not decode but verifies (a client's invalid request gets its answer)."""
        if self.trust.verifier is None:
            return True
        if isinstance(error, TrustError):
            return False
        try:
            doc = json.loads(text)
            self.verify(REQUEST_TOPIC, text, doc if isinstance(doc, dict) else {})
        except Exception:  # noqa: BLE001 - any way it fails: not proven
            return False
        return True

    def verify(self, topic: str, text: str, doc: dict) -> None:
        """Refuse (TrustError) a document whose origin does not verify. A request that is
        the very signed text taken before (a client's re-send, or anyone re-publishing it)
        goes on to the desk, which acknowledges it 'duplicate'; a duplicate of any other
        document is refused (:meth:`msgs_json.trust.Verifier.verify`).
        A request that an earlier run of this planner took (its replay state says so) goes
        on only if its journal restored it (then it is a 'duplicate'): the earlier run
        answered any other, and a client re-sending to a new planner signs it again."""
        if topic != REQUEST_TOPIC:
            self.trust.verify(text, doc)
            return
        key, seen = self.trust.check(text, doc)
        if seen == EARLIER and not self.seen.known(doc.get('request_id', ''),
                                                   doc.get('stamp_ns', 0)):
            assert key is not None
            raise TrustError(f'replayed: seq {doc["signer"]["seq"]} of key {key.key_id} '
                             f'({key.name}) was taken by an earlier run of this planner')
