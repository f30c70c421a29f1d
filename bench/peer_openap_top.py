"""openap-top's cruise optimisation, run by ``bench_openap_top.py`` in the Python that has
openap-top (a venv of its own: it brings CasADi, scikit-learn, cartopy, pandas).

Reads a JSON job (aircraft, origin, destination, initial mass fraction, collocation nodes, the
wind as rows of longitude, latitude, altitude [m], u, v [m/s]) from the file named by the first
argument, writes the optimised trajectory and its solve time as JSON to the second.

Run: ``PEER_PYTHON bench/peer_openap_top.py JOB.json OUT.json`` (``--help``: this text).
"""

from __future__ import annotations

import json
import sys
import time
import warnings

if __name__ == '__main__' and ('-h' in sys.argv[1:] or '--help' in sys.argv[1:]):
    print(__doc__)
    raise SystemExit(0)

COLUMNS = ('ts', 'latitude', 'longitude', 'altitude', 'mach', 'tas', 'mass', 'vertical_rate')


def main(job_path: str, out_path: str) -> None:
    with open(job_path) as f:
        job = json.load(f)
    warnings.simplefilter('ignore')
    import pandas as pd
    from openap import top

    wind = pd.DataFrame(job['wind'], columns=['longitude', 'latitude', 'h', 'u', 'v'])
    wind['ts'] = 0.0
    t0 = time.perf_counter()
    opt = top.Cruise(job['aircraft'], tuple(job['origin']), tuple(job['destination']),
                     m0=job['m0'], use_synonym=True)
    opt.setup(nodes=job['nodes'])
    opt.enable_wind(wind)
    df = opt.trajectory(objective='fuel', return_failed=True)
    solve_s = time.perf_counter() - t0
    status = str(opt.solver.stats().get('return_status', '?'))
    out = {'solve_s': solve_s, 'status': status,
           'trajectory': None if df is None else {c: df[c].astype(float).tolist()
                                                  for c in COLUMNS}}
    with open(out_path, 'w') as f:
        json.dump(out, f)


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2])
