"""Grids refused on what they declare, before their arrays are decoded, and the memory
returned after (issue 22, item 4): the nodes check a document's axes and member count
(wind_ingest.wire.declared_size_problem) before doc_to_ensemble decodes anything."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from grey_quant import quantify
from grey_quant.wire import intervals_to_doc
from tests.conftest import random_ensemble
from wind_ingest.wire import declared_size_problem, ensemble_to_doc


@pytest.mark.parametrize('to_doc', ['ensemble-v1', 'series-v2', 'intervals'])
def test_the_declared_members_and_nodes_are_read_without_decoding(rng, to_doc, monkeypatch):
    ens = random_ensemble(rng, n_members=7)  # 5 x 6 nodes
    series = ens
    doc = {'ensemble-v1': lambda: ensemble_to_doc(ens),
           'series-v2': lambda: ensemble_to_doc(series),
           'intervals': lambda: intervals_to_doc(quantify(series))}[to_doc]()
    doc = json.loads(json.dumps(doc))

    def no_decoding(*_args, **_kwargs):
        raise AssertionError('an array was decoded')

    monkeypatch.setattr('msgs_json.codec.unpack_array', no_decoding)
    monkeypatch.setattr('wind_ingest.wire.unpack_array', no_decoding)
    assert declared_size_problem(doc, 7, 30) is None
    assert declared_size_problem(doc, 6, 30) == '7 members, expected at most 6 (max_members)'
    assert declared_size_problem(doc, 7, 29) == (
        '30 wind-grid nodes, expected at most 29 (max_wind_nodes)')


def test_a_document_without_its_fields_is_left_to_the_decoder():
    assert declared_size_problem({'lat_deg': [1.0]}, 1, 1) is None


CHILD = r'''
import gc, json, sys
import numpy as np
from msgs_json import decode, encode
from wind_ingest import WindEnsemble
from wind_ingest.wire import declared_size_problem, doc_to_ensemble, ensemble_to_doc

def rss(field):
    for line in open('/proc/self/status'):
        if line.startswith(field):
            return int(line.split()[1]) / 1024
rng = np.random.default_rng(1)
lat, lon = np.arange(40.0, 70.0), np.arange(-60.0, 20.0)  # 30 x 80 nodes
members = 1000
east = rng.standard_normal((members, lat.size, lon.size))
text = encode(ensemble_to_doc(WindEnsemble.one_step(lat, lon, east, -east)))
del east
gc.collect()
base = rss('VmRSS')
open('/proc/self/clear_refs', 'w').write('5')
doc = decode(text, 'msgs_json/EnsembleWindGrid', 1 << 30)
problem = declared_size_problem(doc, 200, 1_100_000)
if sys.argv[1] == 'full':
    series = doc_to_ensemble(doc)
peak = rss('VmHWM') - base
del doc
if sys.argv[1] == 'full':
    del series
gc.collect()
after = rss('VmRSS') - base
print(json.dumps({'text_mb': len(text) / 2**20, 'peak_mb': peak, 'after_mb': after,
                  'problem': problem}))
'''


def _measure(mode: str) -> dict:
    run = subprocess.run([sys.executable, '-c', CHILD, mode], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_a_refusal_on_the_declared_shape_costs_no_decoding_and_gives_the_memory_back():
    refused, decoded = _measure('refuse'), _measure('full')
    assert refused['problem'] == '1000 members, expected at most 200 (max_members)'
    # decoding the arrays costs at least their float64 size (2 x 1000 x 30 x 80 x 8 B = 37 MB)
    assert decoded['peak_mb'] - refused['peak_mb'] > 30, (refused, decoded)
    assert refused['after_mb'] < 0.25 * refused['text_mb'] + 8, refused  # given back
    assert np.isfinite(refused['peak_mb'])
