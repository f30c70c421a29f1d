"""Proof of origin for the documents: Ed25519 signatures (PyNaCl), keyrings, no replay.

What is signed: the **exact bytes** of the published text, up to the signature. A signed
document is an ordinary document with two more members: ``signer`` (``key_id`` and a
per-key ``seq``, inside the signed bytes, so neither can be changed or replayed with another
number) and, written last, ``"signature": "<base64 of 64 bytes>"``. The signed bytes are the
text with its final ``,"signature":"..."`` member removed, i.e. ``text[:i] + '}'`` where ``i``
is the last occurrence of ``,"signature":``. Exact bytes rather than a canonical form:
nothing has to re-serialise JSON the same way (float formatting differs between languages),
a verifier in any language needs only a string search and an Ed25519 library, and a
recording keeps the very bytes that were signed.

A key's ``key_id`` is the first 16 hex digits of the SHA-256 of its public key. Roles limit
what a key may sign: ``ingest`` EnsembleWindGrid, ``quantifier`` WindIntervalGrid, ``planner``
TrajectoryInterval and PlanAck, ``client`` PlanRequest.

Key files: ``python -m msgs_json keys generate DIR --name NODE --role ROLE`` writes
``DIR/NODE.key`` (mode 0600; JSON with the secret key) and adds the public key with its name
and role to ``DIR/keyring.json`` (mode 0644). Refused on loading, with one line naming the
file: a key file readable by group or others, a keyring writable by group or others, either
one a symbolic link or not a regular file, or in a folder writable by others.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import os
import stat
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import nacl.exceptions
import nacl.signing

from msgs_json.codec import MessageError
from msgs_json.errors import KeyFileError, TrustError
from msgs_json.files import write_json_atomically

__all__ = ['DUPLICATE', 'EARLIER', 'MAX_SEQ_AHEAD_S', 'NEW', 'ROLES', 'STATE_DIGESTS',
           'DuplicateDocument', 'KeyFileError', 'Keyring', 'Signer', 'TrustError', 'Verifier',
           'generate_key', 'key_id_of', 'signed_bytes']

#: What each role may sign.
ROLES: dict[str, frozenset[str]] = {
    'ingest': frozenset({'msgs_json/EnsembleWindGrid'}),
    'quantifier': frozenset({'msgs_json/WindIntervalGrid'}),
    'planner': frozenset({'msgs_json/TrajectoryInterval', 'msgs_json/PlanAck'}),
    'client': frozenset({'msgs_json/PlanRequest'}),
}

_SIGNATURE_MEMBER = ',"signature":'

#: How far a ``seq`` (the signer's clock in ns) may be ahead of the verifier's clock [s]
#: when ``max_age_s`` is 0 (otherwise ``max_age_s`` is the limit): a seq further ahead is
#: refused, not adopted, or one document from a clock far ahead (or seq 2**63-1) would make
#: every later document of its key look replayed.
MAX_SEQ_AHEAD_S = 300.0


def key_id_of(public_key: bytes) -> str:
    """The key id: the first 16 hex digits of SHA-256 of the 32-byte public key."""
    return hashlib.sha256(public_key).hexdigest()[:16]


def signed_bytes(text: str) -> tuple[bytes, bytes]:
    """Split a signed text into (the bytes that were signed, the signature).

    Raises TrustError if the text carries no signature member at its end.
    """
    i = text.rfind(_SIGNATURE_MEMBER)
    if i < 0:
        raise TrustError('unsigned document (no "signature" member)')
    tail = text[i + len(_SIGNATURE_MEMBER):].rstrip()
    if not (tail.startswith('"') and tail.endswith('"}')):
        raise TrustError('the "signature" member must be the last one, a base64 string')
    try:
        signature = base64.b64decode(tail[1:-2], validate=True)
    except (binascii.Error, ValueError):
        raise TrustError('signature is not base64') from None
    if len(signature) != 64:
        raise TrustError(f'signature of {len(signature)} bytes, expected 64 (Ed25519)')
    return (text[:i] + '}').encode('utf-8'), signature


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode('ascii')


def _read_protected(path: Path, what: str, private: bool) -> str:
    """The text of a key file (``private``: readable by its owner only) or a keyring
    (writable by its owner only), refused with one line naming the file and what is wrong:
    a symbolic link (opened with O_NOFOLLOW, so it is not followed between check and read),
    not a regular file, a mode that lets group or others read a key or change either, or a
    folder that others may write to (they could replace the file)."""
    folder = path.parent
    try:
        folder_mode = os.stat(folder).st_mode
    except OSError as exc:
        raise KeyFileError(f'{path}: not a usable {what} ({exc})') from None
    if folder_mode & stat.S_IWOTH:
        raise KeyFileError(f'{path}: its folder {folder} has mode '
                           f'{stat.S_IMODE(folder_mode):04o}, writable by others (who could '
                           f'replace the {what}); expected not writable by others')
    if os.path.islink(path):
        raise KeyFileError(f'{path}: is a symbolic link; expected the {what} itself')
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as exc:
        raise KeyFileError(f'{path}: not a usable {what} ({exc})') from None
    with os.fdopen(fd, 'rb') as f:
        info = os.fstat(f.fileno())
        mode = stat.S_IMODE(info.st_mode)
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f'{path}: not a regular file; expected the {what}')
        if private and mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise KeyFileError(f'{path}: key file mode {mode:04o}, expected 0600 '
                               '(readable by its owner only)')
        if not private and mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise KeyFileError(f'{path}: {what} mode {mode:04o}, writable by group or '
                               'others; expected 0644 or stricter (written by its owner only)')
        try:
            return f.read(1 << 20).decode('utf-8')
        except (OSError, UnicodeDecodeError) as exc:
            raise KeyFileError(f'{path}: not a usable {what} ({exc})') from None


@dataclass
class Signer:
    """Signs documents with one Ed25519 key; ``seq`` grows with every document."""

    name: str
    role: str
    _key: nacl.signing.SigningKey = field(repr=False)
    key_id: str = ''
    _seq: int = 0
    #: Signing from several threads (the planner signs acks and results on two) must not
    #: give two documents one seq.
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def __post_init__(self):
        self.key_id = key_id_of(bytes(self._key.verify_key))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Signer:
        """A signer from a key file written by :func:`generate_key` (mode must be 0600)."""
        path = Path(path)
        try:
            doc = json.loads(_read_protected(path, 'key file', private=True))
            key = nacl.signing.SigningKey(base64.b64decode(doc['secret_key'], validate=True))
            return cls(str(doc['name']), str(doc['role']), key)
        except KeyFileError:
            raise
        except (OSError, ValueError, KeyError, TypeError, binascii.Error,
                nacl.exceptions.CryptoError) as exc:
            raise KeyFileError(f'{path}: not a usable key file ({exc})') from None

    def sign(self, text: str) -> str:
        """``text`` (an encoded document: one JSON object) with ``signer`` and ``signature``.

        The sequence number is the larger of the last one + 1 and the clock in ns, so it
        keeps growing across restarts of the signing process without stored state.
        """
        if not text.endswith('}') or '"signer":' in text:
            raise MessageError('sign() takes an encoded, unsigned document')
        with self._lock:
            self._seq = seq = max(self._seq + 1, time.time_ns())
        signer = json.dumps({'key_id': self.key_id, 'name': self.name, 'seq': seq},
                            separators=(',', ':'))
        body = text[:-1] + f',"signer":{signer}}}'
        signature = self._key.sign(body.encode('utf-8')).signature
        return body[:-1] + f'{_SIGNATURE_MEMBER}"{_b64(signature)}"}}'


@dataclass(frozen=True)
class TrustedKey:
    key_id: str
    name: str
    role: str
    verify_key: nacl.signing.VerifyKey


class Keyring:
    """Public keys with their names and roles (``keyring.json``)."""

    def __init__(self, keys: dict[str, TrustedKey], path: str = ''):
        self.keys = keys
        self.path = path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Keyring:
        path = Path(path)
        text = _read_protected(path, 'keyring', private=False)
        try:
            doc = json.loads(text)
            keys = {}
            for entry in doc['keys']:
                public = base64.b64decode(entry['public_key'], validate=True)
                key = TrustedKey(key_id_of(public), str(entry['name']), str(entry['role']),
                                 nacl.signing.VerifyKey(public))
                if key.role not in ROLES:
                    raise ValueError(f'key {key.name}: role {key.role!r}, expected one of '
                                     f'{", ".join(ROLES)}')
                if entry.get('key_id', key.key_id) != key.key_id:
                    raise ValueError(f'key {key.name}: key_id does not match its public key')
                keys[key.key_id] = key
        except (OSError, ValueError, KeyError, TypeError, binascii.Error,
                nacl.exceptions.CryptoError) as exc:
            raise KeyFileError(f'{path}: not a usable keyring ({exc})') from None
        return cls(keys, str(path))


class DuplicateDocument(TrustError):
    """The very document taken before (the same key, ``seq`` and signed bytes): genuine, but
    not new. Whoever re-sent it, it is a duplicate, not a replay (a client re-sends the same
    text until acknowledged); only a *different* document with an old ``seq`` is replayed."""

    def __init__(self, message: str, key: TrustedKey):
        super().__init__(message)
        self.key = key


#: What :meth:`Verifier.check` says of a document that passes: new, the very document
#: this verifier took before, or the very document an earlier run of it took (read from its
#: state file).
NEW, DUPLICATE, EARLIER = 'new', 'duplicate', 'earlier'

#: How many digests of the documents taken the state file keeps.
STATE_DIGESTS = 1000


@dataclass
class Verifier:
    """Checks the origin of received documents against a keyring.

    ``max_age_s``: a document whose ``stamp_ns`` is older than this (or more than
    ``max_age_s`` in the future) is refused; 0 turns the window off (replay runs: the
    per-key sequence check still refuses any document not newer than one seen before).
    A ``seq`` more than ``max_age_s`` (0: :data:`MAX_SEQ_AHEAD_S`) ahead of the clock is
    refused and not recorded.

    Duplicates: the digests of the last ``capacity`` documents taken are kept, so the same
    signed text received again is told apart from a replay (:meth:`check`).

    ``state_path`` (optional): a file that keeps each key's last ``seq`` and the digests of
    the last :data:`STATE_DIGESTS` documents taken, replaced atomically after each new one
    and read by :meth:`load_state`, so a document captured before a restart is refused after
    it (the very document an earlier run took is told apart: :data:`EARLIER`).
    """

    keyring: Keyring
    max_age_s: float = 300.0
    last_seq: dict[str, int] = field(default_factory=dict)
    capacity: int = 10000
    #: (key_id, seq) -> SHA-256 of the signed bytes, of the documents taken.
    taken: OrderedDict[tuple[str, int], str] = field(default_factory=OrderedDict)
    state_path: str = ''
    #: The same, of the documents an earlier run took (from the state file).
    earlier: dict[tuple[str, int], str] = field(default_factory=dict)

    def load_state(self) -> int:
        """Read ``state_path`` (none there yet: a first run): how many keys it holds.
        KeyFileError, one line naming the file, if it cannot be used (others could change
        it, a link, not a regular file, not a state file of this kind)."""
        if not self.state_path or not os.path.lexists(self.state_path):
            return 0
        path = Path(self.state_path)
        text = _read_protected(path, 'replay state file', private=False)
        try:
            doc = json.loads(text)
            last = {str(k): int(v) for k, v in doc['last_seq'].items()}
            earlier = {(str(k), int(q)): str(d) for k, q, d in doc['taken']}
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise KeyFileError(f'{path}: not a usable replay state file ({exc}); move it '
                               'aside to start without it (documents taken before would '
                               'then be taken again)') from None
        for key_id, seq in last.items():
            self.last_seq[key_id] = max(seq, self.last_seq.get(key_id, seq))
        self.earlier.update(earlier)
        return len(last)

    def _save_state(self) -> None:
        taken = [*((k, q, d) for (k, q), d in self.earlier.items()
                   if (k, q) not in self.taken),
                 *((k, q, d) for (k, q), d in self.taken.items())][-STATE_DIGESTS:]
        write_json_atomically(self.state_path, {'version': 1, 'last_seq': self.last_seq,
                                                'taken': [list(t) for t in taken]},
                              '.replay-state-', folder_mode=0o700)

    def verify(self, text: str, doc: dict) -> TrustedKey:
        """The key that signed ``text``, whose decoded document is ``doc`` (from
        :func:`msgs_json.decode`, so the text is known to be a valid document); TrustError
        if refused, DuplicateDocument (a TrustError) if it is a document taken before. The
        sequence number is recorded only for documents that pass.
        An earlier run's document (:data:`EARLIER`) passes, once, if it is the last of its
        key that run took: the state it ended with, re-delivered (a latched topic re-sends
        its last document to a restarted node); an older one is replayed.
        """
        key, seen = self.check(text, doc)
        seq = doc['signer']['seq'] if seen != NEW else 0
        if seen == DUPLICATE:
            raise DuplicateDocument(f'duplicate: seq {seq} of key {key.key_id} ({key.name}) '
                                    'is a document taken already', key)
        if seen == EARLIER:
            last = self.last_seq.get(key.key_id, seq)
            if seq < last:  # not the state that run ended with: an older one, replayed
                raise TrustError(f'replayed: seq {seq} of key {key.key_id} ({key.name}) was '
                                 f'taken by an earlier run, which then took {last}')
            self.taken[(key.key_id, seq)] = self.earlier.pop((key.key_id, seq))
        return key

    def check(self, text: str, doc: dict) -> tuple[TrustedKey, str]:
        """The key that signed ``text`` and whether the document is :data:`NEW` or a
        :data:`DUPLICATE` of one taken before (the same signed bytes: verified again, so it
        is genuine); TrustError if refused: also a different document whose ``seq`` is not
        newer than the last of its key (a replay)."""
        body, signature = signed_bytes(text)
        signer = doc.get('signer')
        if not isinstance(signer, dict) or 'key_id' not in signer or 'seq' not in signer:
            raise TrustError('signed document without a readable "signer" '
                             '{"key_id", "seq"}')
        key_id, seq, schema = signer['key_id'], signer['seq'], doc.get('schema')
        if not isinstance(key_id, str) or not isinstance(seq, int) or isinstance(seq, bool):
            raise TrustError(f'signer {signer!r}, expected a key_id string and an integer seq')
        key = self.keyring.keys.get(key_id)
        if key is None:
            raise TrustError(f'signed by unknown key {key_id!r} (not in {self.keyring.path})')
        try:
            key.verify_key.verify(body, signature)
        except nacl.exceptions.BadSignatureError:
            raise TrustError(f'signature of key {key_id} ({key.name}) does not match: the '
                             'document was altered after signing') from None
        if schema not in ROLES[key.role]:
            raise TrustError(f'key {key_id} ({key.name}) has role {key.role!r}, which may '
                             f'not sign {schema!r}')
        digest = hashlib.sha256(body).hexdigest()
        earlier = self.taken.get((key_id, seq))
        if earlier == digest:
            return key, DUPLICATE
        if self.earlier.get((key_id, seq)) == digest:
            return key, EARLIER
        ahead_s = (seq - time.time_ns()) / 1e9
        limit_s = self.max_age_s if self.max_age_s > 0 else MAX_SEQ_AHEAD_S
        if ahead_s > limit_s:  # adopted, it would make every later document look replayed
            raise TrustError(f'seq {seq} of key {key_id} ({key.name}) is {ahead_s:.0f} s ahead '
                             f'of this clock, more than {limit_s:g} s: not taken (its '
                             'signer\'s clock is wrong)')
        last = self.last_seq.get(key_id)
        if last is not None and seq <= last:
            raise TrustError(f'replayed: seq {seq} of key {key_id} ({key.name}) is not newer '
                             f'than {last}' + (', and another document had it' if earlier
                                               else ''))
        if self.max_age_s > 0:
            stamp = doc.get('stamp_ns')
            age_s = (time.time_ns() - stamp) / 1e9 if isinstance(stamp, int) else None
            if age_s is None or abs(age_s) > self.max_age_s:
                raise TrustError(f'stamp {stamp!r} is {age_s if age_s is None else round(age_s)}'
                                 f' s old, expected within {self.max_age_s:g} s')
        before = self.last_seq.get(key_id)
        self.last_seq[key_id] = seq
        self.taken[(key_id, seq)] = digest
        if self.state_path:
            try:
                self._save_state()
            except OSError as exc:  # not kept: not taken either (it could be replayed)
                self.taken.pop((key_id, seq), None)
                if before is None:
                    del self.last_seq[key_id]
                else:
                    self.last_seq[key_id] = before
                raise TrustError(f'not taken: cannot keep the replay state in '
                                 f'{self.state_path} ({exc})') from None
        while len(self.taken) > self.capacity:
            self.taken.popitem(last=False)
        return key, NEW


def generate_key(folder: str | os.PathLike, name: str, role: str) -> Path:
    """Write ``folder/name.key`` (mode 0600) and add its public key to ``folder/keyring.json``."""
    if role not in ROLES:
        raise KeyFileError(f'role {role!r}, expected one of {", ".join(ROLES)}')
    if not name or '/' in name or name.startswith('.'):
        raise KeyFileError(f'name {name!r}, expected a plain file name')
    folder = Path(folder)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)  # a new folder: its owner's only
    key = nacl.signing.SigningKey.generate()
    path = folder / f'{name}.key'
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise KeyFileError(f'{path} exists: a key is never overwritten '
                           '(remove it first)') from None
    with os.fdopen(fd, 'w', encoding='utf-8') as f:
        json.dump({'name': name, 'role': role, 'secret_key': _b64(bytes(key))}, f)
    ring_path = folder / 'keyring.json'
    ring = (json.loads(ring_path.read_text(encoding='utf-8')) if ring_path.exists()
            else {'keys': []})
    public = bytes(key.verify_key)
    ring['keys'] = [k for k in ring['keys'] if k.get('name') != name] + [
        {'key_id': key_id_of(public), 'name': name, 'role': role, 'public_key': _b64(public)}]
    fd = os.open(ring_path.with_name('.keyring.json.new'),
                 os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
    with os.fdopen(fd, 'w', encoding='utf-8') as f:
        os.fchmod(f.fileno(), 0o644)  # whatever the umask: written by its owner only
        f.write(json.dumps(ring, indent=1) + '\n')
    os.replace(ring_path.with_name('.keyring.json.new'), ring_path)
    return path
