"""The QoS profiles of the swarm's topics."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Control-loop data (states, relays, forces, clock): nothing may be dropped in lockstep; the
# depth lets a slow subscriber (the recorder) lag by many steps without losing samples.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Monitoring data (link status, controller state, markers, feedback): the same profile on
# purpose, since the runner computes its metrics from it and must not lose a sample either.
MONITOR_QOS = CONTROL_QOS

# One-shot signals that a late subscriber must still get (latched).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Sensor streams from hardware drivers (motion capture): best effort, the newest few. A
# best-effort reader matches a best-effort writer (vrpn_mocap, natnet_ros2) and a reliable one.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
