"""Benchmark of the message codec on the paper's grid: size and time of encode/decode.

Prints, for the 34-member synthetic ensemble (41 x 101 nodes), its WindIntervalGrid and a
TrajectoryInterval with all member paths: the document size and the median time to encode
(validate + serialise) and to decode (parse + validate + unpack to the model). The raw
float32 size is the baseline the JSON overhead is measured against.
With a throw-away Ed25519 key it also prints the cost of signing an encoded document and of
verifying it (msgs_json.trust: signature over the exact bytes, key and role lookup, sequence
and stamp checks), against decoding the same document in the same run (target: verifying
costs less than decoding).
Run: ``.venv/bin/python bench/bench_msgs.py``.
"""

from __future__ import annotations

import tempfile
import time

import numpy as np

from grey_quant import quantify
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner import plan
from interval_planner.wire import encode_result, result_to_doc
from msgs_json import decode, encode
from msgs_json.trust import Keyring, Signer, Verifier, generate_key
from wind_ingest import synthetic_ensemble
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc


def median_ms(fn, repeat=15):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main():
    ens = synthetic_ensemble()
    iv = quantify(ens)
    result = plan(iv, (30, -90), (60, 10), ensemble=ens)
    cases = [
        ('EnsembleWindGrid (34 members)', ensemble_to_doc(ens), doc_to_ensemble,
         ens.east_mps.size * 2 * 4),
        ('WindIntervalGrid', intervals_to_doc(iv), doc_to_intervals, iv.east_lo_mps.size * 6 * 4),
        ('TrajectoryInterval (+34 members)', result_to_doc(result, 'bench'), lambda d: d, None),
    ]
    folder = tempfile.mkdtemp()
    roles = {'EnsembleWindGrid': 'ingest', 'WindIntervalGrid': 'quantifier',
             'TrajectoryInterval': 'planner'}
    for role in roles.values():
        generate_key(folder, role, role)
    keyring = Keyring.load(f'{folder}/keyring.json')
    for name, doc, to_model, raw_bytes in cases:
        text = encode(doc)
        enc = median_ms(lambda doc=doc: encode(doc))
        dec = median_ms(lambda text=text, to_model=to_model: to_model(decode(text)))
        raw = f', raw float32 {raw_bytes / 1e6:.2f} MB (x{len(text) / raw_bytes:.2f})' \
            if raw_bytes else ''
        print(f'{name:34s} {len(text) / 1e6:6.2f} MB{raw}; encode {enc:6.1f} ms, '
              f'decode {dec:6.1f} ms median')
        schema = doc['schema']
        signer = Signer.load(f"{folder}/{roles[schema.split('/')[1]]}.key")
        signed = signer.sign(text)
        sign = median_ms(lambda text=text, signer=signer: signer.sign(text))

        signed_doc = decode(signed)  # a node decodes first, then verifies the text

        def verify(signed=signed, signed_doc=signed_doc):
            verifier = Verifier(keyring)  # fresh: the sequence check passes every time
            verifier.verify(signed, signed_doc)

        ver = median_ms(verify)
        print(f'{"":34s} sign {sign:6.2f} ms, verify {ver:6.2f} ms median: verify / decode '
              f'= {ver / dec:.2f}  [target < 1]')
    # What the planner node and the fleet write: the result straight from its path arrays.
    fast = median_ms(lambda: encode_result(result, 'bench'))
    slow = median_ms(lambda: encode(result_to_doc(result, 'bench')))
    print(f'{"TrajectoryInterval (+34 members)":34s} encode_result {fast:6.1f} ms against '
          f'encode(result_to_doc) {slow:6.1f} ms in the same run: x{slow / fast:.1f}')


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main()
