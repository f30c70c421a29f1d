"""Planned paths as nav_msgs/Path, in the planner node's 'wgs84' lon/lat convention, and
the node's latched /plan/path/{lower,upper,mean} publishers.

``header.frame_id = 'wgs84'``; each pose has ``position.x`` = longitude [deg east]
(continuous along the path, as in the result document: past 180 across the antimeridian),
``position.y`` = latitude [deg north], ``position.z`` = the node's altitude [m] (a 3-D
plan's pressure altitude of its flight level; 0 in a 2-D plan), and an orientation whose yaw
is the
direction of the next leg on the lon/lat plane (ENU: 0 = east, counter-clockwise positive).
"""

from __future__ import annotations

import functools
import math
import threading
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile

from interval_planner.planner import Path, TrajectoryInterval

__all__ = ['LatchedPaths', 'path_message']


def path_message(path: Path, stamp: Time) -> PathMsg:
    """A planned path as nav_msgs/Path in the 'wgs84' lon/lat convention of this module."""
    msg = PathMsg()
    msg.header.frame_id = 'wgs84'
    msg.header.stamp = stamp
    lats, lons = path.lat_deg, path.lon_deg
    alts = path.altitude_m if path.altitude_m is not None else np.zeros(len(lats))
    for k, (lat, lon) in enumerate(zip(lats, lons, strict=True)):
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(lon), float(lat)
        pose.pose.position.z = float(alts[k])
        nxt = min(k + 1, len(lats) - 1)
        prv = nxt - 1
        yaw = math.atan2(lats[nxt] - lats[prv], lons[nxt] - lons[prv])
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.poses.append(pose)
    return msg


class LatchedPaths:
    """A node's /plan/path/{lower,upper,mean} publishers: latched, and a path is built only
    for a topic someone listens to (the nav_msgs/Path of 401 poses costs as much as the
    plan); a subscriber that comes later gets the latest path at once."""

    NAMES = ('lower', 'upper', 'mean')

    def __init__(self, node: Node, qos: QoSProfile):
        self._node = node
        self._lock = threading.Lock()
        self._latest: TrajectoryInterval | None = None
        #: The paths of the latest result not built yet (nobody listened).
        self.unsent: set[str] = set()
        self.publishers = {name: node.create_publisher(
            PathMsg, f'/plan/path/{name}', qos, event_callbacks=PublisherEventCallbacks(
                matched=functools.partial(self._on_matched, name)))
            for name in self.NAMES}

    def publish(self, result: TrajectoryInterval) -> None:
        """The paths of ``result``, now to the topics that have subscribers, later to the
        others."""
        with self._lock:
            self._latest = result
            self.unsent = set(self.publishers)
            for name, pub in self.publishers.items():
                if pub.get_subscription_count() > 0:
                    self._send(name)

    def _send(self, name: str) -> None:  # with _lock held
        assert self._latest is not None
        path = path_message(getattr(self._latest, name), self._node.get_clock().now().to_msg())
        self.publishers[name].publish(path)
        self.unsent.discard(name)

    def _on_matched(self, name: str, status: Any) -> None:
        if status.current_count_change > 0:
            with self._lock:
                if name in self.unsent and self._latest is not None:
                    self._send(name)
