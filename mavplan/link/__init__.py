"""The ground-station side of the MAVLink mission protocol.

``timing``, ``wire``, ``machine``, ``upload``, ``download``, ``commands`` (gathered in
``transfer``): pure state machines (no sockets, no sleeping); ``connection``: pymavlink
connections, heartbeat discovery; ``signing``: MAVLink 2 keys; ``client``: the operations
over a real link, and what a script needs around them. Importing this package does not import pymavlink's ``mavutil``.
"""

from mavplan.link.client import (
    HOME_REFUSE_DISTANCE_M,
    PARTS,
    FenceCheck,
    PartReport,
    UploadReport,
    VehicleLink,
    cancelled_upload_message,
    connect,
    download_mission,
    mission_speed_m_s,
    substitute_missing_home,
    upload_mission,
)
from mavplan.link.connection import ConnectionUrlError, VehicleInfo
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
    "HOME_REFUSE_DISTANCE_M",
    "PARTS",
    "FenceCheck",
    "PartReport",
    "ConnectionUrlError",
    "cancelled_upload_message",
    "mission_speed_m_s",
    "substitute_missing_home",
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
