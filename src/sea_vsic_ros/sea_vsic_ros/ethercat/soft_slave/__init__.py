"""A software EtherCAT slave (ESC registers, SII, CoE SDO, remappable PDOs, process-data
watchdog) with a CiA 402 drive and an SEA pedal behind it, for testing the bridge
against the real SOEM master over a veth pair inside a network namespace."""

from .drive import SeaDrive, SeaPedalModel  # noqa: F401
from .esc import SoftEsc  # noqa: F401
