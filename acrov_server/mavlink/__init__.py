"""The MAVLink 2 endpoint: ground stations (QGroundControl, Cockpit, MAVProxy) see an ArduSub submarine.

Off unless ``acrov serve --mavlink URL``. docs/mavlink.md has the message, mode and parameter
maps; :mod:`.service` runs it in a thread of its own, off the control loop.
"""

from .service import MavlinkService
from .signing import signing_key

__all__ = ["MavlinkService", "signing_key"]
