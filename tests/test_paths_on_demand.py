"""nav_msgs/Path messages are built only for topics someone listens to, and a subscriber that
comes after the plan still gets the latest path at once (latched)."""

from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.wire import intervals_to_doc
from interval_planner.node import IntervalPlannerNode
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, RESULT_QOS
from tests.test_robustness import SMALL, ensemble_doc
from wind_ingest.wire import doc_to_ensemble


def test_a_late_path_subscriber_gets_the_latest_path(ros):
    ens = doc_to_ensemble(decode(encode(ensemble_doc(1, 'f'))))
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(intervals_to_doc(quantify(ens)))))
    node = ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: results)
    assert node.paths.unsent == {'lower', 'upper', 'mean'}  # nobody listened: none built
    late = ros.listen('/plan/path/upper', LATCHED_QOS, msg_type=PathMsg)
    assert ros.spin_until(lambda: late)
    doc = decode(results[-1].data)
    poses = [(p.pose.position.y, p.pose.position.x) for p in late[-1].poses]
    assert poses == [tuple(p) for p in doc['upper']['path']]
    assert node.paths.unsent == {'lower', 'mean'}
