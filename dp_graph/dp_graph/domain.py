"""The ROS domain of the processes we start, without ROS: a fresh domain id and the environment.

Every process the project starts runs with loopback-only discovery unless the
caller says otherwise, and on a domain id of its own, so that leftover or
parallel graphs never cross-talk.
"""

from __future__ import annotations

import os
import random

#: The discovery range our processes get unless the environment already names one.
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"


def fresh_domain_id() -> int:
    """A domain id other than the caller's, so that leftover or parallel graphs never cross-talk."""
    taken = os.environ.get("ROS_DOMAIN_ID", "")
    choices = [d for d in range(1, 102) if str(d) != taken]
    return random.SystemRandom().choice(choices)


def ros_env(domain_id: int) -> dict:
    """The environment of every process we start: our domain, loopback-only discovery."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DEFAULT_DISCOVERY_RANGE)
    env["PYTHONUNBUFFERED"] = "1"
    return env
