"""The main job (`make demo`): the pipeline end to end, in time, the frozen plan beside."""

import json
import subprocess
import sys

from ros_common.ros import local_ros_env


def test_the_demo_plans_in_time_and_prints_the_frozen_plan_beside(tmp_path, ros_domain):
    out = tmp_path / 'plan.json'
    run = subprocess.run([sys.executable, '-m', 'pipeline_bringup.demo', '--domain-id',
                          str(ros_domain), '--output', str(out)],
                         env=local_ros_env(ros_domain), capture_output=True, text=True,
                         timeout=400)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    doc = json.loads(out.read_text())
    settings = doc['settings']
    assert doc['status'] == 'ok' and settings['time_model'] == 'in_time'
    assert len(settings['valid_times']) == 5  # config/demo.yaml: 5 steps 3 h apart
    assert settings['departure_time'] == settings['valid_times'][0]
    inside, total = doc['coverage']['members_inside'], doc['coverage']['members']
    assert total == 34 and inside <= total
    # The guarantee in time, on the members planned in time (hypothesis of the interval).
    times = [m['time_s'] for m in doc['members']]
    assert doc['lower']['time_s'] <= min(times) and max(times) <= doc['upper']['time_s']
    assert 'beside the frozen wind of that step' in run.stdout
    frozen_rows = [line.split() for line in run.stdout.splitlines()
                   if line.strip().split(' ')[0] in ('lower', 'upper', 'mean', 'no_wind')]
    assert [r[0] for r in frozen_rows] == ['lower', 'upper', 'mean', 'no_wind']
    assert int(frozen_rows[3][1]) == int(frozen_rows[3][2])  # no wind: time does not matter
    assert 'nodes stopped cleanly' in run.stdout
