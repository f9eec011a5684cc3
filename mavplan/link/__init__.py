"""The ground-station side of the MAVLink mission protocol.

``transfer``: pure state machines (no sockets, no sleeping); ``connection``: pymavlink
connections, heartbeat discovery; ``signing``: MAVLink 2 keys; ``client``: the operations
over a real link. Importing this package does not import pymavlink's ``mavutil``.
"""

from mavplan.link.client import UploadReport, VehicleLink, download_mission, upload_mission
from mavplan.link.connection import VehicleInfo, connect
from mavplan.link.signing import SigningKey, load_signing_key, parse_signing_key, passphrase_to_key
from mavplan.link.transfer import (
    DEFAULT_TIMEOUTS,
    SLOW_LINK_TIMEOUTS,
    MissionType,
    Outcome,
    Timeouts,
    TransferResult,
    VehicleHolds,
)

__all__ = [
    "DEFAULT_TIMEOUTS",
    "SLOW_LINK_TIMEOUTS",
    "MissionType",
    "Outcome",
    "SigningKey",
    "Timeouts",
    "TransferResult",
    "UploadReport",
    "VehicleHolds",
    "VehicleInfo",
    "VehicleLink",
    "connect",
    "download_mission",
    "load_signing_key",
    "parse_signing_key",
    "passphrase_to_key",
    "upload_mission",
]
