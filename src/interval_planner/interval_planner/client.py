"""A client of the planner that keeps the delivery contract (see interval_planner.delivery).

``/plan/request`` is volatile: a request published before the planner subscribes is lost,
and any subscriber (a recorder) satisfies a plain "wait for a subscriber". This helper waits
for the planner node itself, sends, waits for its acknowledgement on ``/plan/ack`` and sends
again (same ``stamp_ns``, so the planner sees a duplicate, never a second request) until one
comes; then it waits for the one result. If the planner that took the request goes away and
comes back (a restart: the new process has none of the old one's queue, unless it restored
it from its journal) the client sends the same request again (the same text; signed again,
with a new ``seq``, when it signs), once per new planner, and waits for its ack again: a
planner that restored the request acknowledges it 'duplicate' and plans it once, one that
did not takes it as new. Either way there is one result.

"The planner came back" is read from the ROS graph: every subscription of the planner node
on ``/plan/request`` has an endpoint GID (the DDS global id, new in every process); a GID of
that node that the request was not sent to is a new planner. No message field is needed,
and a planner that died without a word (SIGKILL) is noticed as soon as the new one is
discovered, even while the old one's endpoint has not yet timed out of the graph::

    client = PlanClient(node)
    doc = client.plan(PlanRequest('AF123-0913', (45.0, -60.0), (50.0, -5.0), tas_mps=236.0))

With ``keyring`` (and optionally ``planner_key``, the planner key's name or key_id) the
client takes only acks and results that verify as signed by a ``planner`` key of that
keyring, within ``max_age_s``: the first such result for the id is the answer; anything
else with the id (unsigned, forged, another role's, a replay) is ignored, and the last
reason is in the timeout's message. Without it, it takes any result with the id (the last
wins), as any peer could publish one.

A volatile topic delivers nothing to a subscription matched later, and a new process
discovers the others one by one: before its first send a client waits until it is
``discovery_s`` old (as the recorder waits before it says ready), and before every send up
to ``match_wait_s`` until its request publisher has matched every
subscription on ``/plan/request`` that the graph shows, so that a recorder that is running
(``ros_common.recorder``) gets the request too.

It imports rclpy: use it from ROS programs, not from the algorithm modules.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import rclpy
from rclpy.node import Node
from std_msgs.msg import String

from interval_planner.errors import PlanTimeout
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import MessageError, decode, encode
from msgs_json.trust import DuplicateDocument, Keyring, Signer, TrustError, Verifier
from ros_common.ros import REQUEST_QOS, RESULT_QOS

__all__ = ['PlanClient', 'PlanTimeout']


class PlanClient:
    """Requests plans from the planner node ``planner_name`` through ``node``."""

    def __init__(self, node: Node, planner_name: str = 'interval_planner',
                 spin: Callable[[float], None] | None = None, signer: Signer | None = None,
                 keyring: Keyring | None = None, planner_key: str = '',
                 max_age_s: float = 300.0, discovery_s: float = 2.0,
                 match_wait_s: float = 2.0):
        self.node = node
        #: The first send waits until this client is ``discovery_s`` old (so that it has
        #: discovered every subscriber already running, a recorder included); every send
        #: waits up to ``match_wait_s`` for :meth:`matched_all`.
        self.discovery_s, self.match_wait_s = discovery_s, match_wait_s
        self._created = time.monotonic()
        #: Signs every request (a ``client`` key) for planners that verify.
        self.signer = signer
        #: With a keyring, only acks and results that verify, signed by a ``planner`` key
        #: (``planner_key``: that key's name or key_id only), are taken, for the ids plan()
        #: waits for: one verifier per id and topic (the planner signs results on two
        #: threads, so one topic's documents need not come in the order they were signed).
        self.keyring, self.max_age_s, self.planner_key = keyring, max_age_s, planner_key
        self._verifiers: dict[tuple[str, str], Verifier] = {}
        #: Why the last ack or result for an id we wait for was not taken (for the timeout).
        self.refused: list[str] = []
        self.planner_name = planner_name
        #: How to serve callbacks for up to the given seconds (default: spin this node).
        self._spin = spin or (lambda timeout_s: rclpy.spin_once(node, timeout_sec=timeout_s))
        self._requests = node.create_publisher(String, '/plan/request', REQUEST_QOS)
        self._acks: dict[str, dict] = {}
        self._results: dict[str, str] = {}
        self._wanted: set[str] = set()  # the ids plan() waits for
        node.create_subscription(String, '/plan/ack', self._on_ack, REQUEST_QOS)
        node.create_subscription(String, '/plan/result', self._on_result, RESULT_QOS)

    def _on_ack(self, msg: String) -> None:
        try:
            doc = decode(msg.data, 'msgs_json/PlanAck')
        except MessageError:
            return
        if self.keyring is None or (doc['request_id'] in self._wanted and self._from_planner(
                'ack', msg.data, doc)):
            self._acks[doc['request_id']] = doc

    def _from_planner(self, topic: str, text: str, doc: dict) -> bool:
        """Whether a decoded ack or result may be taken: always without a keyring; with
        one, only if it verifies as a planner key's (the one named ``planner_key``)."""
        if self.keyring is None:
            return True
        verifier = self._verifiers.setdefault((doc['request_id'], topic),
                                              Verifier(self.keyring, self.max_age_s))
        try:
            key = verifier.verify(text, doc)
        except TrustError as exc:
            if not isinstance(exc, DuplicateDocument):
                self.refused.append(f'{topic} for {doc.get("request_id")!r}: {exc}')
                del self.refused[:-10]
            return False
        if key.role != 'planner' or self.planner_key not in ('', key.name, key.key_id):
            self.refused.append(f'{topic} for {doc.get("request_id")!r}: signed by '
                                f'{key.name} ({key.role}), not {self.planner_key or "a planner"}')
            return False
        return True

    def planner_gids(self) -> set[bytes]:
        """The endpoint GIDs of the planner node's subscriptions on /plan/request: one per
        planner process (a restarted planner has a new one)."""
        return {bytes(info.endpoint_gid) for info in
                self.node.get_subscriptions_info_by_topic('/plan/request')
                if info.node_name == self.planner_name}

    def _on_result(self, msg: String) -> None:
        try:
            doc = json.loads(msg.data)  # validated below, only for the ids we wait for
        except ValueError:
            return
        if not (isinstance(doc, dict) and isinstance(doc.get('request_id'), str)):
            return
        rid = doc['request_id']
        if self.keyring is None:
            self._results[rid] = msg.data
        elif rid in self._wanted and rid not in self._results:  # the first verified one
            try:
                doc = decode(msg.data, 'msgs_json/TrajectoryInterval')
            except MessageError:
                return
            if self._from_planner('result', msg.data, doc):
                self._results[rid] = msg.data

    def planner_ready(self) -> bool:
        """Whether the planner node (not just any subscriber) listens on /plan/request."""
        return any(info.node_name == self.planner_name for info in
                   self.node.get_subscriptions_info_by_topic('/plan/request'))

    def matched_all(self) -> bool:
        """Whether the request publisher has matched every subscription the graph shows on
        /plan/request: a request published now reaches each of them (reliable), a recorder
        included, which a volatile topic does not promise to a subscription not yet matched."""
        return (self._requests.get_subscription_count()
                >= self.node.count_subscribers('/plan/request'))

    def wait_for_planner(self, timeout_s: float = 30.0) -> None:
        if not self._spin_until(self.planner_ready, timeout_s):
            raise PlanTimeout(f'no {self.planner_name!r} subscribed to /plan/request within '
                              f'{timeout_s:g} s')

    def plan(self, request: PlanRequest, timeout_s: float = 120.0,
             retry_s: float = 2.0) -> dict:
        """Send ``request`` and return its TrajectoryInterval document (ok or error).

        Sends again (the same text) until the planner acknowledges it, and again whenever
        a new planner process appears before the result (see the module). Raises
        PlanTimeout if the planner does not take it or answer within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        rid = request.request_id
        self._results.pop(rid, None)
        self._acks.pop(rid, None)
        self._wanted.add(rid)
        try:
            return self._plan(request, rid, deadline, timeout_s, retry_s)
        finally:
            self._wanted.discard(rid)
            self._verifiers.pop((rid, 'ack'), None)
            self._verifiers.pop((rid, 'result'), None)

    def _plan(self, request: PlanRequest, rid: str, deadline: float, timeout_s: float,
              retry_s: float) -> dict:
        doc = request_to_doc(request)
        stamp = doc['stamp_ns']
        text = encode(doc)  # one stamp: a resend is a duplicate
        if self.signer is not None:
            text = self.signer.sign(text)  # signed once per planner: a resend is the same
        sent_to: set[bytes] = set()  # the planner processes the request was sent to

        def acked() -> bool:
            ack = self._acks.get(rid)
            return ack is not None and ack['request_stamp_ns'] == stamp

        def left() -> float:
            return max(0.0, deadline - time.monotonic())

        while rid not in self._results:
            while not acked() and rid not in self._results:
                self.wait_for_planner(left())
                gids = self.planner_gids()
                if not gids <= sent_to:  # a first send, or a new planner: let all match
                    self._spin_until(lambda: time.monotonic() >= self._created
                                     + self.discovery_s, min(self.discovery_s, left()))
                # Every send: a subscription that appeared since (a recorder) is matched
                # first (returns at once where all are).
                self._spin_until(self.matched_all, min(self.match_wait_s, left()))
                if self.signer is not None and sent_to and not gids <= sent_to:
                    # A new planner: to it, the text an earlier run took is a replay (its
                    # replay state refuses it). Signed again: a new seq, the same stamp.
                    text = self.signer.sign(encode(doc))
                sent_to.update(gids)
                self._requests.publish(String(data=text))
                self._spin_until(lambda: acked() or rid in self._results, min(retry_s, left()))
                if time.monotonic() >= deadline:
                    raise PlanTimeout(f'request {rid!r} not acknowledged within '
                                      f'{timeout_s:g} s' + self._why())
            # Acknowledged: wait for the result, or for a planner it was not sent to.
            if not self._spin_until(lambda: rid in self._results
                                    or not self.planner_gids() <= sent_to, left()):
                raise PlanTimeout(f'request {rid!r} was accepted but not answered within '
                                  f'{timeout_s:g} s' + self._why())
            if rid not in self._results:  # a new planner: it may not have the request
                self._acks.pop(rid, None)
        return decode(self._results[rid], 'msgs_json/TrajectoryInterval')

    def _why(self) -> str:
        return f' (not taken: {self.refused[-1]})' if self.refused else ''

    def _spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() >= deadline:
                return False
            self._spin(0.05)
        return True
