"""Signed documents on the ROS side: the parameters every node declares for them, signing
what it publishes and verifying what it receives (the pure part is :mod:`msgs_json.trust`).

Parameters (read-only, set at start; :data:`TRUST_PARAMETERS`, which every node that uses
:class:`NodeTrust` declares in its table):

- ``signing_key``: a key file (``python -m msgs_json keys generate``); the node signs every
  document it publishes. Empty: it publishes unsigned documents.
- ``trusted_keys``: a keyring file; the node then drops, and reports on ``/diagnostics``,
  every received document that is unsigned, signed by an unknown key or one whose role may
  not sign that schema, altered after signing, or replayed (a different document whose
  ``seq`` is not newer than the last of its key); the very document taken before is a
  *duplicate*, which a node may take as such (the planner acknowledges a re-sent request
  'duplicate'). Empty: it accepts documents without checking their origin, and says so once
  at start.
- ``max_age_s``: with a keyring, refuse documents whose ``stamp_ns`` is further than this
  from the node's clock; 0 turns the window off, for a *replay run*: fresh nodes on a domain
  of their own re-check a recording's signatures and its per-key sequence (each document
  once, in order), while a live node, having seen the keys' newer sequence numbers, still
  refuses any replayed old document.
- ``replay_state_file``: with a keyring, the file that keeps each key's last ``seq`` and the
  digests of the last documents taken (:class:`msgs_json.trust.Verifier`), so a document
  captured before a restart is still refused after it; the very document the earlier run
  took, re-delivered on a latched topic, is taken again. Empty: the planner uses
  ``STATE_FILE.replay.json`` beside its journal when it has ``state_file``; otherwise
  nothing is kept and a restarted node knows no earlier ``seq``. ``~`` and ``$VARIABLES``
  are expanded; a file others could change, a link, or one that cannot be read stops the
  node at start.
"""

from __future__ import annotations

import os

from rclpy.exceptions import ParameterException
from rclpy.node import Node

from msgs_json.trust import NEW, KeyFileError, Keyring, Signer, TrustedKey, Verifier
from ros_common.params import Param

__all__ = ['TRUST_PARAMETERS', 'NodeTrust']

TRUST_PARAMETERS = (
    Param('signing_key', 'string', '', 'Key file to sign published documents with '
          '(empty: unsigned).', read_only=True),
    Param('trusted_keys', 'string', '', 'Keyring: verify the origin of received documents '
          '(empty: no verification).', read_only=True),
    Param('max_age_s', 'double', 300.0, 'With a keyring: largest age of a received '
          'document [s]; 0: no window (replay runs).', range=(0.0, 1e9), read_only=True),
    Param('replay_state_file', 'string', '', 'With a keyring: file keeping each key\'s last '
          'seq, so replays stay refused across restarts (empty: the planner\'s '
          'STATE_FILE.replay.json with state_file, else none).', read_only=True),
)


class NodeTrust:
    """The signing key and the keyring of one node, from its parameters (declared already:
    :data:`TRUST_PARAMETERS`)."""

    def __init__(self, node: Node, default_state_file: str = ''):
        key_path = node.get_parameter('signing_key').value
        ring_path = node.get_parameter('trusted_keys').value
        state_path = node.get_parameter('replay_state_file').value or default_state_file
        state_path = os.path.expandvars(os.path.expanduser(state_path)) if state_path else ''
        try:
            self.signer = Signer.load(key_path) if key_path else None
            keyring = Keyring.load(ring_path) if ring_path else None
            self.verifier = (Verifier(keyring, node.get_parameter('max_age_s').value,
                                      state_path=state_path)
                             if keyring is not None else None)
            if self.verifier is not None:
                self.verifier.load_state()
        except KeyFileError as exc:  # stops the node at start: one line, exit 2
            raise ParameterException(str(exc), ['signing_key', 'trusted_keys',
                                                'replay_state_file']) from None
        if self.verifier is None:
            node.get_logger().warning('no trusted_keys: received documents are accepted '
                                      'without checking who signed them')

    def sign(self, text: str) -> str:
        """``text`` signed with the node's key, or unchanged without one."""
        return self.signer.sign(text) if self.signer is not None else text

    def verify(self, text: str, doc: dict) -> TrustedKey | None:
        """The key that signed ``text`` (decoded: ``doc``), None without a keyring;
        TrustError if refused."""
        return self.verifier.verify(text, doc) if self.verifier is not None else None

    def check(self, text: str, doc: dict) -> tuple[TrustedKey | None, str]:
        """The key that signed ``text`` and whether the document is new or the very one
        taken before (:meth:`msgs_json.trust.Verifier.check`); (None, 'new') without a
        keyring; TrustError if refused."""
        return self.verifier.check(text, doc) if self.verifier is not None else (None, NEW)
