"""The DP operator console: one web page (HTTP and WebSocket) on a live graph or on a bag.

``dp-console`` serves the page with aiohttp. The web side (:mod:`.app`, :mod:`.security`,
:mod:`.commands`, :mod:`.alarms`, the page under ``static/``) talks to a :class:`.backend.Backend`
only: :mod:`.bag` replays a recorded run, :mod:`.live` follows a running graph through rclpy.
Nothing but :mod:`.live` imports ROS, so the rest is tested without it.
"""
