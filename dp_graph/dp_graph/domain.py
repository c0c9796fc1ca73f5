"""The ROS domain of the processes we start, without ROS: a fresh domain id and the environment.

Every process the project starts runs with loopback-only discovery unless the
caller says otherwise, and on a domain id of its own, so that leftover or
parallel graphs never cross-talk.
"""

from __future__ import annotations

import os
import random
from collections.abc import MutableMapping

#: The discovery range our processes get unless the environment already names one.
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"
#: The variables by which Fast DDS (2.x, 3.x) finds an XML profile file; either one set wins over ours.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: The project's Fast DDS profile (discovery timing only), beside the default vehicle and controller.
PROFILE_FILE = "fastdds.xml"


def discovery_defaults(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """Fill in ``env`` (``os.environ`` or a child's) what the caller has not set: range and DDS profile.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, and the project's ``fastdds.xml``
    as Fast DDS's default profile: participants announce themselves every 0.5 s
    instead of 3 s, so that one missed in a graph's start-up burst is found
    within half a second. Call it before rclpy creates the first node.
    """
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DEFAULT_DISCOVERY_RANGE)
    if not any(env.get(name) for name in PROFILE_VARIABLES):
        from dp_core.config import CONFIG_DIR

        profile = CONFIG_DIR / PROFILE_FILE
        if profile.is_file():
            env[PROFILE_VARIABLES[0]] = str(profile)
    return env


def fresh_domain_id() -> int:
    """A domain id other than the caller's, so that leftover or parallel graphs never cross-talk."""
    taken = os.environ.get("ROS_DOMAIN_ID", "")
    choices = [d for d in range(1, 102) if str(d) != taken]
    return random.SystemRandom().choice(choices)


def ros_env(domain_id: int) -> dict:
    """The environment of every process we start: our domain, discovery defaults, one BLAS thread.

    A node's matrices are a few rows by a few columns, which OpenBLAS never splits across
    threads; yet on import it starts one worker per further core, which spins before it sleeps
    (about 0.15 CPU-s per process on two cores). ``OPENBLAS_NUM_THREADS`` set by the caller wins.
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    discovery_defaults(env)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONUNBUFFERED"] = "1"
    return env
