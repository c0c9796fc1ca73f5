"""``navigation`` node: ``dp/sim/odom`` to ``dp/nav/odom``, a pass-through with optional noise.

Names are relative: resolved in the node's namespace. ``diagnostics`` at 1 Hz
of the wall clock (it forwards bytes and reads no stamps in lock-step).

With every noise level 0 (the default) the serialized message is forwarded
untouched, so lock-step runs stay bit-identical to the reference simulation.
With noise, seeded Gaussian measurement noise is added to position, heading
and velocities (a stand-in for a navigation system's error, Fig. 1).
"""

from __future__ import annotations

import math
import sys

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from dp_core.errors import InputError
from dp_core.measurement import MeasurementNoise
from dp_graph import diagnostics, ros


class NavigationNode(Node):
    def __init__(self, **kwargs):
        super().__init__("navigation", **kwargs)
        d = lambda name, desc: ros.declare(self, name, 0.0, desc, low=0.0, high=1.0e3)  # noqa: E731
        noise = MeasurementNoise(
            position_std=d("noise.position_std", "std of north/east position noise (m); 0: off"),
            heading_std=math.radians(d("noise.heading_std_deg", "std of heading noise (deg); 0: off")),
            velocity_std=d("noise.velocity_std", "std of surge/sway velocity noise (m/s); 0: off"),
            yaw_rate_std=math.radians(d("noise.yaw_rate_std_deg_s", "std of yaw-rate noise (deg/s); 0: off")),
            seed=ros.declare(self, "noise.seed", 0, "seed of the noise generator", low=0, high=2**31 - 1),
        )
        self.noise = noise if noise.enabled else None
        self.rejections = ros.Rejections(self)
        self.lockstep = ros.declare_common(self, vehicle=False, rate=False)["lockstep"]
        self.pub = self.create_publisher(Odometry, ros.TOPIC_NAV_ODOM, ros.QOS_STEP)
        self.create_subscription(
            Odometry, ros.TOPIC_SIM_ODOM, self.on_odom, ros.control_input_qos(self.lockstep), raw=True
        )
        self.forwarded = diagnostics.StepRate()
        # Lock-step: once per second of sim time, on the states' stamps, as the stepping nodes
        # do (a short run can end within a second of wall time, before a wall-clock timer fires).
        self.diagnostics = diagnostics.Diagnostics(self, lockstep=self.lockstep)
        self.diagnostics.add("odometry", self._diagnose)

    def _diagnose(self, status) -> None:
        rate = self.forwarded.rate()
        status.add("forward_rate_Hz", rate)
        status.add("forwarded", self.forwarded.steps)
        status.add("noise", self.noise is not None)
        status.summary(
            diagnostics.OK, f"{rate:.1f} odometry messages/s forwarded" + (" with noise" if self.noise else "")
        )

    def on_odom(self, data: bytes) -> None:
        self.forwarded.step()
        if self.lockstep:
            stamp = ros.raw_stamp_ns(data)
            if stamp is not None:
                self.diagnostics.tick(stamp)
        if self.noise is None:
            self.pub.publish(data)  # forwarded as serialized: no decode, no re-encode
            return
        msg = deserialize_message(data, Odometry)
        try:
            eta, nu = ros.state_of(msg)
        except InputError:
            self.pub.publish(msg)  # the controller judges and counts bad measurements
            return
        eta, nu = self.noise.apply(eta, nu)
        out = ros.odometry(eta, nu, msg.header.stamp)
        self.pub.publish(out)


def main(argv=None) -> int:
    return ros.main(NavigationNode, argv, loop="events")


if __name__ == "__main__":
    sys.exit(main())
