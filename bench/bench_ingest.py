"""Benchmark: read and crop the 51-member ECMWF ENS file and publish it (target <= 2 s).

Measures, in one process on loopback (its own ROS domain): reading the GRIB file with
ecCodes, deriving geostrophic winds, cropping, encoding the EnsembleWindGrid, and publishing
it until a subscriber has received it. The baseline printed beside it is the time to only
read the file's raw bytes, the floor any reader pays.

The file is decoded in a child process (``wind_ingest.backends.isolate.run_isolated``), as
the node and the command lines do; the same read in this process (``isolated=False``,
interleaved) gives the isolation's cost. The first read of a process, which starts the reader
helper and loads ecCodes' tables, is timed apart.
Run: ``.venv/bin/python bench/bench_ingest.py``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

FILE = Path(__file__).resolve().parents[1] / 'tests/data/' \
    'ecmwf_ens51_z500_20120920T00_step96_metview.grib'


def main(repeat: int = 7):
    from ros_common.ros import local_ros_env

    os.environ.update(local_ros_env(int(os.environ.get('BENCH_ROS_DOMAIN', '88'))))
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from msgs_json import encode
    from ros_common.ros import LATCHED_QOS
    from wind_ingest import Area, load_forecast
    from wind_ingest.backends.grib import read_grib
    from wind_ingest.wire import ensemble_to_doc

    rclpy.init()
    node = Node('bench_ingest')
    pub = node.create_publisher(String, '/bench/ensemble', LATCHED_QOS)
    got = []
    node.create_subscription(String, '/bench/ensemble', lambda m: got.append(time.perf_counter()),
                             LATCHED_QOS)
    area = Area(25, 65, -50, 20)
    start = time.perf_counter()
    load_forecast(FILE, area=area, geostrophic=True)
    first = time.perf_counter() - start
    stages = {'read+geostrophic+crop': [], 'encode': [], 'publish->received': [], 'total': []}
    raw, in_process = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        FILE.read_bytes()
        raw.append(time.perf_counter() - start)
        start = time.perf_counter()
        read_grib(FILE, geostrophic=True, area=area, isolated=False)
        in_process.append(time.perf_counter() - start)
        start = time.perf_counter()
        ens = load_forecast(FILE, area=area, geostrophic=True)
        read = time.perf_counter()
        text = encode(ensemble_to_doc(ens))
        encoded = time.perf_counter()
        n = len(got)
        pub.publish(String(data=text))
        while len(got) == n:
            rclpy.spin_once(node, timeout_sec=0.01)
        stages['read+geostrophic+crop'].append(read - start)
        stages['encode'].append(encoded - read)
        stages['publish->received'].append(got[-1] - encoded)
        stages['total'].append(got[-1] - start)
    node.destroy_node()
    rclpy.try_shutdown()
    print(f'{FILE.name}: {ens.n_members} members, {ens.shape[2]} x {ens.shape[3]} nodes after '
          f'crop, document {len(text) / 1e6:.2f} MB')
    for name, values in stages.items():
        print(f'  {name:24s} {1e3 * np.median(values):7.1f} ms median')
    total = np.median(stages['total'])
    print(f'  read, crop and publish: {total:.2f} s  [target <= 2 s]; raw file read '
          f'{1e3 * np.median(raw):.2f} ms ({total / np.median(raw):.0f}x)')
    isolated, here = np.median(stages['read+geostrophic+crop']), np.median(in_process)
    print(f'  child process: read {1e3 * isolated:.1f} ms vs {1e3 * here:.1f} ms in this '
          f'process (+{1e3 * (isolated - here):.1f} ms); first read of the process '
          f'{1e3 * first:.0f} ms (starts the reader helper)')


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main()
