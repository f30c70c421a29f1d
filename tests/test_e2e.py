"""End to end: colcon build, executables resolved as `ros2 run` does, three processes."""

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grey_quant.wire import doc_to_intervals
from interval_planner import Planner, PlannerConfig, plan
from msgs_json import decode
from ros_common.ros import LATCHED_QOS, RESULT_QOS, local_ros_env
from tests.ros_helpers import Domain, RosHarness
from wind_ingest.wire import doc_to_ensemble

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('wind_ingest', 'grey_quant', 'interval_planner', 'msgs_json', 'ros_common',
            'pipeline_bringup')


@pytest.fixture(scope='module')
def e2e_domain():
    """A ROS domain of this module's own (see ros_helpers.Domain)."""
    domain = Domain()
    yield domain.id
    domain.release()


@pytest.fixture(scope='module')
def workspace(tmp_path_factory, e2e_domain):
    """`colcon build` of src/ into a temporary workspace; the environment of its setup.bash
    (in the module's own ROS domain)."""
    root = tmp_path_factory.mktemp('ws')
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent))
    assert colcon, 'colcon is installed into the venv by requirements.txt'
    build = subprocess.run(
        [colcon, '--log-base', str(root / 'log'), 'build', '--base-paths', str(REPO / 'src'),
         '--build-base', str(root / 'build'), '--install-base', str(root / 'install')],
        capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    # Exactly what `source install/setup.bash` gives a shell.
    dump = subprocess.run(['bash', '-c', f'source {root}/install/setup.bash && env -0'],
                          capture_output=True, check=True, timeout=60).stdout
    env = dict(item.split('=', 1) for item in dump.decode().split('\0') if '=' in item)
    return root / 'install', local_ros_env(e2e_domain, env)


def ros2_run_path(env, package, executable) -> str:
    """What `ros2 run package executable` executes: <prefix>/lib/<package>/<executable>,
    with the prefix found through the ament index of AMENT_PREFIX_PATH."""
    code = ('import sys; from ament_index_python.packages import get_package_prefix; '
            'print(get_package_prefix(sys.argv[1]))')
    prefix = subprocess.run([sys.executable, '-c', code, package], env=env, check=True,
                            capture_output=True, text=True).stdout.strip()
    path = os.path.join(prefix, 'lib', package, executable)
    assert os.access(path, os.X_OK), path
    return path


def test_schemas_are_installed_under_share(workspace):
    install, _ = workspace
    names = sorted(p.name for p in (install / 'msgs_json/share/msgs_json/schemas').iterdir())
    assert names == ['EnsembleWindGrid.schema.json', 'PlanAck.schema.json',
                     'PlanRequest.schema.json',
                     'TrajectoryInterval.schema.json', 'WindIntervalGrid.schema.json',
                     'common.schema.json']


def test_pipeline_of_three_processes(workspace):
    install, env = workspace
    exes = [ros2_run_path(env, pkg, exe) for pkg, exe in (
        ('wind_ingest', 'wind_ingest_node'), ('grey_quant', 'grey_quant_node'),
        ('interval_planner', 'interval_planner_node'))]
    for exe in exes:
        assert exe.startswith(str(install))
    # The installed code runs, not the source tree.
    where = subprocess.run([sys.executable, '-c', 'import interval_planner; '
                            'print(interval_planner.__file__)'], env=env, check=True,
                           capture_output=True, text=True).stdout
    assert where.startswith(str(install))
    ros = RosHarness(domain_id=int(env['ROS_DOMAIN_ID']))
    procs = []
    try:
        ensembles = ros.listen('/wind/ensemble', LATCHED_QOS)
        intervals = ros.listen('/wind/intervals', LATCHED_QOS)
        results = ros.listen('/plan/result', RESULT_QOS)
        procs = [subprocess.Popen([exe], env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE) for exe in exes]
        assert ros.spin_until(lambda: results and ensembles and intervals, timeout_s=120), \
            [p.poll() for p in procs]
        doc = decode(results[0].data, 'msgs_json/TrajectoryInterval')
        ens = doc_to_ensemble(decode(ensembles[-1].data))
        iv = doc_to_intervals(decode(intervals[-1].data))
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        codes = [p.wait(30) for p in procs]
        stderr = [p.stderr.read().decode() for p in procs]
        ros.close()
    assert codes == [0, 0, 0], stderr
    assert all('Traceback' not in s for s in stderr), stderr
    # The same inputs through the library give the same result.
    config = PlannerConfig()
    ref = plan(iv, (30, -90), (60, 10), config, ensemble=ens,
               planner=Planner(iv.lat_deg, iv.lon_deg, config))
    assert doc['forecast_id'] == ens.forecast_id == iv.forecast_id
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        assert doc[name]['time_s'] == getattr(ref, name).time_s
        np.testing.assert_array_equal(np.array(doc[name]['path'])[:, 0],
                                      np.round(getattr(ref, name).lat_deg, 6))
    assert [m['time_s'] for m in doc['members']] == [m.time_s for m in ref.members]
    assert doc['coverage']['members'] == 34


def run_with_parameter(workspace, package, executable, parameter):
    _, env = workspace
    return subprocess.run([ros2_run_path(env, package, executable), '--ros-args', '-p',
                           parameter], env=env, capture_output=True, text=True, timeout=60)


def test_bad_override_exits_2_with_one_line(workspace):
    proc = run_with_parameter(workspace, 'grey_quant', 'grey_quant_node', 'c:=-1.0')
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        'error: invalid parameter: Invalid parameter value (-1.0) for parameter. Reason: '
        'Parameter c out of range Min: 0.01, Max: 10.0, value: -1.0: c']


def test_unknown_parameter_is_refused_with_a_hint(workspace):
    proc = run_with_parameter(workspace, 'pipeline_bringup', 'pipeline', 'fanot:=5')
    assert proc.returncode == 2
    assert "unknown parameter 'fanot' (did you mean 'fanout'?)" in proc.stderr
    assert 'Traceback' not in proc.stderr
