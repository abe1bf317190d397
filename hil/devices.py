"""Where the tests find the real drives' EDS files (shared data, never committed: no licence).

``GESTURE_SUPERVISOR_DEVICES`` names the directory; by default ``../shared/devices`` next to
the checkout, when it exists. A test that needs a file skips with :func:`device_eds`'s reason.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "GESTURE_SUPERVISOR_DEVICES"
ADI_FIRMWARE_EDS = "adi-ardagvmotor.eds"  # the Analog Devices AGV motor controller's dictionary
ADI_BAREBONES_EDS = "adi-agv-cia402-profile-velocity-barebones.eds"
ADI_VENDOR_ID = 0xFFFF1234  # 0x1018:01 of both files
ADI_PRODUCT_CODE = 0x00000000  # 0x1018:02 (the [DeviceInfo] ProductNumber 123 is not what it reports)
_DEFAULT_DIR = Path(__file__).resolve().parents[2] / "shared" / "devices"


def device_eds(name: str) -> Path | str:
    """The EDS file ``name`` from the shared devices directory, or why it is not available."""
    directory = Path(os.environ[ENV]) if os.environ.get(ENV) else _DEFAULT_DIR
    path = directory / name
    if path.is_file():
        return path
    return f"{path} not found: set {ENV} to the directory of the shared EDS files (not in the repository)"
