"""armhil: the host side. The armctl CLI (armhil.cli), talking to the firmware
(armhil.client), the stack launcher (armhil.stack), tracing, metrics and the
firmware core's kinematics through ctypes (armhil.fwcore). The protocol, bus
selection and configs it shares with the plant are the armproto package."""

from armproto import ROOT, ArmhilError, RejectedError

__all__ = ["ROOT", "ArmhilError", "RejectedError", "__version__"]
__version__ = "0.1.0"
