"""DDS plumbing: one participant per process on a chosen domain and network interface,
Unitree's topic names, and byte-level readers/writers for the 500 Hz messages.

QoS are cyclonedds' defaults on both sides, as Unitree's SDK uses them (its ChannelFactory
passes no QoS), so the stack's endpoints match Unitree's clients and the robot's.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import os
import socket

from cyclonedds._clayer import ddspy_take, ddspy_write  # the byte-level calls cyclonedds' own read/write use
from cyclonedds.core import InstanceState, SampleState, ViewState
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.internal import dds_c_t, load_cyclonedds
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

TOPIC_LOWCMD = "rt/lowcmd"
TOPIC_ARM_SDK = "rt/arm_sdk"
TOPIC_LOWSTATE = "rt/lowstate"
TOPIC_ODOM = "rt/odommodestate"  # the G1's odometry service publishes here at 500 Hz (rt/lf/... at 20 Hz)
TOPIC_SIM_TRUTH = "sim/truth"  # the DDS sim server only: ground truth for metrics
ARM_SDK_WEIGHT_SLOT = 29  # rt/arm_sdk: motor_cmd[29].q is the blend weight


def rpc_topics(service: str) -> tuple[str, str]:
    """Unitree's RPC channel names: (request, response)."""
    return f"rt/api/{service}/request", f"rt/api/{service}/response"


class DdsSetupError(ConnectionError):
    pass


_DDSC = load_cyclonedds()  # the C library cyclonedds-python itself loaded


def _matched(entity, fn: str, status_type) -> int:
    """Matched remote endpoints of a writer/reader through the C API, which 0.10.x and 11.x share
    (cyclonedds-python 0.10 has no get_matched_subscriptions)."""
    st = status_type()
    ret = getattr(_DDSC, fn)(ctypes.c_int32(entity._ref), ctypes.byref(st))
    if ret < 0:
        raise DdsSetupError(f"{fn} failed (DDS return code {ret})")
    return int(st.current_count)


def writer_matched(writer) -> int:
    return _matched(writer, "dds_get_publication_matched_status", dds_c_t.publication_matched_status)


def reader_matched(reader) -> int:
    return _matched(reader, "dds_get_subscription_matched_status", dds_c_t.subscription_matched_status)


def interfaces() -> list[str]:
    return [name for _, name in socket.if_nameindex()]


def config_xml(iface: str | None) -> str:
    """The CycloneDDS configuration Unitree's SDK builds: pin to one interface, or autodetermine."""
    nic = (f'<NetworkInterface name="{iface}" priority="default" multicast="default"/>' if iface
           else '<NetworkInterface autodetermine="true" priority="default" multicast="default"/>')
    return (f'<?xml version="1.0" encoding="UTF-8" ?><CycloneDDS><Domain Id="any"><General><Interfaces>{nic}'
            f'</Interfaces></General></Domain></CycloneDDS>')


_DOMAINS: dict[int, tuple[Domain, DomainParticipant, str | None]] = {}


def participant(domain: int, iface: str | None) -> DomainParticipant:
    """The process's participant on ``domain`` (created once; a second interface is refused)."""
    if not 0 <= domain <= 232:
        raise DdsSetupError(f"--domain {domain}: DDS domain ids are 0..232 (Unitree: 0 = robot, 1 = simulator)")
    if iface is not None and iface not in interfaces():
        raise DdsSetupError(f"--iface {iface!r}: no such network interface; this machine has "
                            f"{', '.join(interfaces())}. On the robot's network use the NIC wired to the G1 "
                            f"(often enp... or eth0, address 192.168.123.x); for the sim server use lo.")
    if domain in _DOMAINS:
        dom, dp, have = _DOMAINS[domain]
        if have != iface:
            raise DdsSetupError(f"domain {domain} already opened on interface {have!r} in this process")
        return dp
    if os.environ.get("CYCLONEDDS_URI") and iface is None:
        dom = None  # the user's own configuration wins
    else:
        dom = Domain(domain, config_xml(iface))
    dp = DomainParticipant(domain)
    _DOMAINS[domain] = (dom, dp, iface)
    return dp


class BytesWriter:
    """A DataWriter of ``idl_type`` fed pre-encoded CDR bytes (see codec.py)."""

    def __init__(self, dp: DomainParticipant, name: str, idl_type):
        self.topic = Topic(dp, name, idl_type)
        self.writer = DataWriter(dp, self.topic)
        self.sent = 0

    def write(self, cdr: bytes) -> None:
        ret = ddspy_write(self.writer._ref, cdr)
        if ret < 0:
            raise DdsSetupError(f"write on {self.topic.name} failed (DDS return code {ret})")
        self.sent += 1

    def matched(self) -> int:
        return writer_matched(self.writer)

    @property
    def handle(self) -> int:
        h = ctypes.c_uint64()  # through the C API: cyclonedds-python 0.10 mis-types the handle as bytes
        ret = _DDSC.dds_get_instance_handle(ctypes.c_int32(self.writer._ref), ctypes.byref(h))
        if ret < 0:
            raise DdsSetupError(f"dds_get_instance_handle on {self.topic.name} failed (DDS return code {ret})")
        return h.value


ANY_SAMPLE = SampleState.Any | ViewState.Any | InstanceState.Any
CYCLONEDDS_VERSION = importlib.metadata.version("cyclonedds")
ROBOT_DDS_SERIES = "0.10"  # what the G1's services and Unitree's SDKs speak; 11.x does not interoperate with it
SPEAKS_ROBOT_DDS = CYCLONEDDS_VERSION.startswith(ROBOT_DDS_SERIES)


def version_hint() -> str:
    """What to say when a robot is silent and this process speaks a DDS the robot does not."""
    if SPEAKS_ROBOT_DDS:
        return ""
    return (f" This process runs cyclonedds {CYCLONEDDS_VERSION}; the G1 speaks {ROBOT_DDS_SERIES}.x and the two do "
            f"not discover each other: install with make (cyclonedds 0.10.2 built against Debian's cyclonedds-dev).")


def _take(ref: int, n: int):
    # cyclonedds-python 0.10's take has no state mask (it takes samples in any state, as ANY_SAMPLE)
    return ddspy_take(ref, n) if CYCLONEDDS_VERSION.startswith("0.") else ddspy_take(ref, ANY_SAMPLE, n)
HANDLE_MASK = (1 << 64) - 1  # instance handles are uint64; cyclonedds-python hands some back as signed


class BytesReader:
    """A DataReader of ``idl_type`` that hands back the CDR bytes of each new sample."""

    def __init__(self, dp: DomainParticipant, name: str, idl_type, depth: int = 64):
        # keep-last ``depth``: every sample since the last take() is seen (history is not
        # a request-offered QoS, so this still matches any writer)
        self.topic = Topic(dp, name, idl_type)
        self.reader = DataReader(dp, self.topic, qos=Qos(Policy.History.KeepLast(depth)))

    def take(self, n: int = 64) -> list[bytes]:
        ret = _take(self.reader._ref, n)
        if isinstance(ret, int):
            raise DdsSetupError(f"take on {self.topic.name} failed (DDS return code {ret})")
        return [data for data, info in ret if info.valid_data]

    def take_with_writers(self, n: int = 64) -> list[tuple[bytes, int]]:
        """Like ``take``, each sample with its writer's instance handle (``BytesWriter.handle`` of the sender)."""
        ret = _take(self.reader._ref, n)
        if isinstance(ret, int):
            raise DdsSetupError(f"take on {self.topic.name} failed (DDS return code {ret})")
        return [(data, info.publication_handle & HANDLE_MASK) for data, info in ret if info.valid_data]

    def publishers(self) -> int:
        """Writers matched to this reader: live ones and, until their lease ends, ones whose process died."""
        return reader_matched(self.reader)
