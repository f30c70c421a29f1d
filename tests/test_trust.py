"""Signed documents (msgs_json.trust), checked with an independent Ed25519 implementation
(the `cryptography` package, where installed) and against hand-made forgeries."""

import base64
import json
import os
import stat
import time

import pytest

from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import MessageError, decode, encode
from msgs_json.__main__ import main as msgs_main
from msgs_json.trust import (
    DuplicateDocument,
    KeyFileError,
    Keyring,
    Signer,
    TrustError,
    Verifier,
    generate_key,
    signed_bytes,
)


def request_text() -> str:
    """A fresh request (its stamp is now: documents older than max_age_s are refused)."""
    return encode(request_to_doc(PlanRequest('r-1', (41.0, -10.0), (43.5, -5.0))))


@pytest.fixture
def keys(tmp_path):
    for name, role in (('client', 'client'), ('ingest', 'ingest')):
        generate_key(tmp_path, name, role)
    ring = Keyring.load(tmp_path / 'keyring.json')
    return tmp_path, ring


def test_keys_generate_writes_a_private_key_and_a_keyring(tmp_path, capsys):
    assert msgs_main(['keys', 'generate', str(tmp_path), '--name', 'planner',
                      '--role', 'planner']) == 0
    mode = stat.S_IMODE(os.stat(tmp_path / 'planner.key').st_mode)
    assert mode == 0o600
    ring = json.loads((tmp_path / 'keyring.json').read_text())
    assert [(k['name'], k['role']) for k in ring['keys']] == [('planner', 'planner')]
    assert 'secret_key' not in (tmp_path / 'keyring.json').read_text()
    assert msgs_main(['keys', 'generate', str(tmp_path), '--name', 'planner',
                      '--role', 'planner']) == 2  # never overwritten
    assert 'exists' in capsys.readouterr().err


def test_a_signed_document_decodes_and_verifies(keys):
    folder, ring = keys
    signer = Signer.load(folder / 'client.key')
    text = signer.sign(request_text())
    doc = decode(text, 'msgs_json/PlanRequest')  # the envelope is part of the schema
    assert doc['signer']['key_id'] == signer.key_id and doc['signer']['name'] == 'client'
    assert Verifier(ring).verify(text, decode(text)).name == 'client'
    # The signed bytes are the text without its last member, as the README says.
    body, signature = signed_bytes(text)
    assert body.decode() == text[:text.rfind(',"signature":')] + '}'
    assert json.loads(body)['signer']['seq'] == doc['signer']['seq']


def test_an_independent_ed25519_verifies_the_signature(keys):
    ed25519 = pytest.importorskip('cryptography.hazmat.primitives.asymmetric.ed25519')
    folder, _ = keys
    text = Signer.load(folder / 'client.key').sign(request_text())
    entry = next(k for k in json.loads((folder / 'keyring.json').read_text())['keys']
                 if k['name'] == 'client')
    public = ed25519.Ed25519PublicKey.from_public_bytes(base64.b64decode(entry['public_key']))
    i = text.rfind(',"signature":')
    public.verify(base64.b64decode(json.loads(text)['signature']), (text[:i] + '}').encode())


def forged(folder, role='client'):
    generate_key(folder / 'other', 'mallory', role)
    return Signer.load(folder / 'other' / 'mallory.key')


def test_each_forgery_is_refused_with_its_reason(keys):
    folder, ring = keys
    client = Signer.load(folder / 'client.key')
    ingest = Signer.load(folder / 'ingest.key')
    genuine = client.sign(request_text())
    cases = {
        'unsigned': (request_text(), 'unsigned document'),
        'unknown-key': (forged(folder).sign(request_text()), 'signed by unknown key'),
        'one-number-changed': (genuine.replace('41.0', '41.5'), 'does not match'),
        'seq-changed': (genuine.replace('"seq":1', '"seq":2'), 'does not match'),
        'wrong-role': (ingest.sign(request_text()), "role 'ingest', which may not sign"),
        'no-key-id': (genuine.replace('"key_id":', '"kid":'), 'readable "signer"'),
        'signature-not-last': (genuine[:-1] + ',"x":1}', 'must be the last'),
    }
    for case, (text, reason) in cases.items():
        try:
            doc = decode(text, 'msgs_json/PlanRequest')
        except MessageError as exc:  # the schema refuses some forgeries already
            assert case in ('no-key-id', 'signature-not-last'), (case, exc)
            doc = json.loads(text)
        with pytest.raises(TrustError, match=reason):
            Verifier(ring).verify(text, doc)


def test_replays_and_stale_documents_are_refused(keys, monkeypatch):
    folder, ring = keys
    client = Signer.load(folder / 'client.key')
    first, second = client.sign(request_text()), client.sign(request_text())
    verifier = Verifier(ring)
    verifier.verify(second, decode(second))
    with pytest.raises(TrustError, match='replayed: seq'):
        verifier.verify(first, decode(first))  # older than one already seen
    with pytest.raises(DuplicateDocument, match='duplicate: seq .* is a document taken'):
        verifier.verify(second, decode(second))  # the very same text: a duplicate
    assert verifier.check(second, decode(second))[1] == 'duplicate'
    with pytest.raises(TrustError, match='does not match'):
        verifier.check(second.replace('r-1', 'r-9'), decode(second))  # altered: refused
    twin = Signer.load(folder / 'client.key')
    twin._seq = json.loads(second)['signer']['seq'] - 1
    other = encode(request_to_doc(PlanRequest('r-3', (41.0, -10.0), (43.5, -5.0))))
    with monkeypatch.context() as m:
        m.setattr(time, 'time_ns', lambda: 0)  # a clock that does not pass the twin's seq
        other = twin.sign(other)
    assert json.loads(other)['signer']['seq'] == json.loads(second)['signer']['seq']
    with pytest.raises(TrustError, match='replayed: .*another document had it'):
        verifier.verify(other, decode(other))  # the same seq, other bytes
    old = client.sign(encode(request_to_doc(PlanRequest('r-2', (41.0, -10.0), (43.5, -5.0)),
                                            stamp_ns=1_000_000_000)))
    with pytest.raises(TrustError, match=r'expected within 300 s'):
        Verifier(ring).verify(old, decode(old))
    assert Verifier(ring, max_age_s=0).verify(old, decode(old)).name == 'client'


def test_sequence_numbers_grow_across_signer_restarts(keys):
    folder, _ = keys
    seqs = [json.loads(Signer.load(folder / 'client.key').sign(request_text()))['signer']['seq']
            for _ in range(3)]  # a new process each time
    assert seqs == sorted(seqs) and len(set(seqs)) == 3


def test_key_files_readable_by_others_are_refused(keys):
    folder, _ = keys
    os.chmod(folder / 'client.key', 0o644)
    with pytest.raises(KeyFileError, match='mode 0644, expected 0600'):
        Signer.load(folder / 'client.key')
    (folder / 'broken.key').write_text('{"name": "x"}')
    os.chmod(folder / 'broken.key', 0o600)
    with pytest.raises(KeyFileError, match='not a usable key file'):
        Signer.load(folder / 'broken.key')
    (folder / 'ring.json').write_text('{"keys": [{"name": "x", "role": "boss", '
                                      '"public_key": "AAAA"}]}')
    with pytest.raises(KeyFileError, match='not a usable keyring'):
        Keyring.load(folder / 'ring.json')


@pytest.mark.parametrize('case', ['key 0666', 'keyring 0666', 'keyring 0620', 'folder 0777',
                                  'key symlink', 'keyring symlink', 'key fifo'])
def test_key_and_keyring_files_others_could_change_are_refused(tmp_path, case):
    """One line each, naming the file and what is wrong; a file that is not there is read
    through no link (O_NOFOLLOW)."""
    folder = tmp_path / 'keys'
    generate_key(folder, 'client', 'client')
    key, ring = folder / 'client.key', folder / 'keyring.json'
    assert stat.S_IMODE(os.stat(ring).st_mode) == 0o644
    Signer.load(key), Keyring.load(ring)  # as generated: usable
    if case == 'key 0666':
        os.chmod(key, 0o666)
        load, reason = (lambda: Signer.load(key)), f'{key}: key file mode 0666, expected 0600'
    elif case.startswith('keyring 0'):
        mode = int(case.split()[1], 8)
        os.chmod(ring, mode)
        load, reason = (lambda: Keyring.load(ring)), (
            f'{ring}: keyring mode {mode:04o}, writable by group or others')
    elif case == 'folder 0777':
        os.chmod(folder, 0o777)
        load = lambda: Signer.load(key)  # noqa: E731
        reason = f'{key}: its folder {folder} has mode 0777, writable by others'
        with pytest.raises(KeyFileError, match='writable by others'):
            Keyring.load(ring)
    elif case == 'key symlink':
        link = tmp_path / 'link.key'
        link.symlink_to(key)
        load, reason = (lambda: Signer.load(link)), f'{link}: is a symbolic link'
    elif case == 'keyring symlink':
        link = tmp_path / 'ring.json'
        link.symlink_to(ring)
        load, reason = (lambda: Keyring.load(link)), f'{link}: is a symbolic link'
    else:
        fifo = folder / 'fifo.key'
        os.mkfifo(fifo, 0o600)
        load, reason = (lambda: Signer.load(fifo)), f'{fifo}: not a regular file'
    with pytest.raises(KeyFileError) as info:
        load()
    assert str(info.value).startswith(reason) and '\n' not in str(info.value)


def test_generate_key_writes_the_keyring_0644_whatever_the_umask(tmp_path):
    old = os.umask(0o000)
    try:
        generate_key(tmp_path / 'k', 'a', 'client')
        generate_key(tmp_path / 'k', 'b', 'planner')
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / 'k' / 'keyring.json').st_mode) == 0o644
    assert {k.name for k in Keyring.load(tmp_path / 'k' / 'keyring.json').keys.values()} == {
        'a', 'b'}


@pytest.mark.parametrize('max_age_s', [300.0, 0.0])
def test_a_seq_far_ahead_of_the_clock_is_refused_not_adopted(keys, max_age_s):
    """One genuine document from a clock far ahead (or seq 2**63-1) would otherwise make
    every later document of its key 'replayed' until the verifier restarts."""
    folder, ring = keys
    verifier = Verifier(ring, max_age_s=max_age_s)
    for ahead in (2**63 - 1, time.time_ns() + 301 * 10**9):
        client = Signer.load(folder / 'client.key')
        client._seq = ahead - 1  # its clock: far ahead
        text = client.sign(request_text())
        assert json.loads(text)['signer']['seq'] == ahead
        with pytest.raises(TrustError) as info:
            verifier.verify(text, decode(text))
        assert f'seq {ahead} of key' in str(info.value) and 'more than 300 s' in str(info.value)
    later = Signer.load(folder / 'client.key').sign(request_text())  # a clock that is right
    assert verifier.verify(later, decode(later)).name == 'client'
    soon = Signer.load(folder / 'client.key')
    soon._seq = time.time_ns() + 10 * 10**9  # 10 s ahead: within the limit, taken
    text = soon.sign(request_text())
    assert verifier.verify(text, decode(text)).name == 'client'


def test_replay_state_survives_a_verifier_restart(keys, tmp_path):
    """With a state file, a document captured before a restart is refused after it; the
    very document the earlier run took is told apart (EARLIER), and the last of its key
    passes verify() once (a latched topic re-delivers it), an older one does not; a later
    document is taken."""
    folder, ring = keys
    client = Signer.load(folder / 'client.key')
    state = tmp_path / 'state' / 'replay.json'
    captured, unseen, last = (client.sign(request_text()) for _ in range(3))
    first = Verifier(ring, state_path=str(state))
    assert first.load_state() == 0  # none yet
    first.verify(captured, decode(captured))
    first.verify(last, decode(last))
    assert stat.S_IMODE(os.stat(state).st_mode) == 0o600
    again = Verifier(ring, state_path=str(state))
    assert again.load_state() == 1
    with pytest.raises(TrustError, match='replayed: seq'):  # older than the earlier run's
        again.verify(unseen, decode(unseen))
    assert again.check(captured, decode(captured))[1] == 'earlier'
    with pytest.raises(TrustError, match='taken by an earlier run, which then took'):
        again.verify(captured, decode(captured))  # not the last: an older state, replayed
    assert again.verify(last, decode(last)).name == 'client'  # once: the earlier run's
    with pytest.raises(DuplicateDocument):
        again.verify(last, decode(last))
    assert Verifier(ring).verify(captured, decode(captured))  # without the state: taken
    newer = client.sign(request_text())
    assert again.verify(newer, decode(newer)).name == 'client'
    state.chmod(0o666)
    with pytest.raises(KeyFileError, match='replay state file mode 0666, writable by group'):
        Verifier(ring, state_path=str(state)).load_state()
    state.chmod(0o600)
    state.write_text('{"last_seq": 7}')
    with pytest.raises(KeyFileError, match='not a usable replay state file'):
        Verifier(ring, state_path=str(state)).load_state()


def test_a_replay_state_that_cannot_be_written_refuses_the_document(keys, tmp_path):
    """Not kept, not taken: the same document is refused again (not a 'duplicate'), and is
    taken once the state can be written."""
    folder, ring = keys
    client = Signer.load(folder / 'client.key')
    (tmp_path / 'state').write_text('')  # a file where its folder should be (even root
    verifier = Verifier(ring, state_path=str(tmp_path / 'state' / 'replay.json'))  # fails)
    text = client.sign(request_text())
    for _ in range(2):
        with pytest.raises(TrustError, match='not taken: cannot keep the replay state'):
            verifier.verify(text, decode(text))
    (tmp_path / 'state').unlink()
    assert verifier.verify(text, decode(text)).name == 'client'


def test_signing_from_threads_gives_every_document_its_own_seq(keys):
    from concurrent.futures import ThreadPoolExecutor
    folder, _ = keys
    client = Signer.load(folder / 'client.key')
    with ThreadPoolExecutor(4) as pool:
        texts = list(pool.map(lambda _: client.sign(request_text()), range(400)))
    assert len({json.loads(t)['signer']['seq'] for t in texts}) == 400
