"""MAVLink 2: frames, missions and QGC WPL files, the ground-station link, a simulated vehicle, link faults.

pymavlink picks its protocol version when ``mavutil`` is first imported: MAVLink 2
(``MAVLINK20``) is set here, once, before any module of this package imports it.
If pymavlink was already imported for MAVLink 1, ``MISSION_ITEM_INT`` would lack
``mission_type``; that is reported at once instead of failing mid-upload.
"""

import os
import sys

os.environ.setdefault("MAVLINK20", "1")
if "pymavlink.mavutil" in sys.modules and sys.modules["pymavlink.mavutil"].mavlink.WIRE_PROTOCOL_VERSION != "2.0":
    raise ImportError("pymavlink was imported for MAVLink 1 before leafnbv.flight.mavlink: "
                      "set MAVLINK20=1 in the environment (or import leafnbv.flight.mavlink first)")
