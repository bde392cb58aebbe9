"""Unitree's G1 locomotion RPC (service ``sport``) over DDS: a client that speaks it to the
robot or the sim server, and the server side that the sim server answers with.

Protocol (unitree_sdk2_python rpc/): a ``Request_`` on ``rt/api/sport/request`` carries
``header.identity = (id, api_id)`` and a JSON ``parameter``; the service answers a
``Response_`` on ``rt/api/sport/response`` with the same identity, ``status.code`` (0 = ok)
and JSON ``data``. Ids are ``time.monotonic_ns()`` as in Unitree's client.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Callable

from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from . import idl
from .dds import rpc_topics, writer_matched

LOCO_SERVICE = "sport"  # renamed from "loco" by firmware (unitree_sdk2_python #91)
LOCO_API_VERSION = "1.0.0.0"
API_VERSION = 1  # RPC_API_ID_INTERNAL_API_VERSION
GET_FSM_ID, GET_FSM_MODE, SET_FSM_ID, SET_VELOCITY = 7001, 7002, 7101, 7105
FSM_ZERO_TORQUE, FSM_DAMP, FSM_STAND_UP, FSM_START = 0, 1, 4, 500
OK, ERR_TIMEOUT, ERR_NOT_IMPL, ERR_PARAMETER = 0, 3104, 3203, 3204
# Unitree's motion switcher (service ``motion_switcher``): which motion control mode owns the robot ("" = none: debug
# mode, low-level control is free); ReleaseMode gives the motors up
MOTION_SWITCHER_SERVICE, MOTION_SWITCHER_API_VERSION = "motion_switcher", "1.0.0.1"
MS_CHECK_MODE, MS_SELECT_MODE, MS_RELEASE_MODE = 1001, 1002, 1003
ERR_CLIENT_SEND, ERR_UNKNOWN = 3102, 3001


class LocoClient:
    """Speaks the G1 loco RPC. Each call blocks until the response or ``timeout_s`` and returns
    ``(code, data)``; code 3104 means no service answered."""

    def __init__(self, dp, service: str = LOCO_SERVICE, timeout_s: float = 1.0):
        req, resp = rpc_topics(service)
        self._w = DataWriter(dp, Topic(dp, req, idl.Request_))
        self._r = DataReader(dp, Topic(dp, resp, idl.Response_))
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._pending: dict[int, idl.Response_] = {}

    def call(self, api_id: int, parameter: dict | None = None) -> tuple[int, str]:
        rid = time.monotonic_ns()
        hdr = idl.RequestHeader_(idl.RequestIdentity_(rid, api_id), idl.RequestLease_(0), idl.RequestPolicy_(0, False))
        with self._lock:
            t_match = time.monotonic() + self.timeout_s
            while not writer_matched(self._w) and time.monotonic() < t_match:
                time.sleep(0.01)  # as Unitree's Write: wait until the service's reader is matched
            if not writer_matched(self._w):
                return ERR_TIMEOUT, ""
            self._w.write(idl.Request_(hdr, json.dumps(parameter or {}), []))
            deadline = time.monotonic() + self.timeout_s
            while time.monotonic() < deadline:
                for s in self._r.take(16):
                    if not isinstance(s, InvalidSample):
                        self._pending[s.header.identity.id] = s
                if rid in self._pending:
                    r = self._pending.pop(rid)
                    if r.header.identity.api_id != api_id:
                        return 3105, ""  # RPC_ERR_CLIENT_API_NOT_MATCH
                    return r.header.status.code, r.data
                time.sleep(0.002)
        return ERR_TIMEOUT, ""

    def wait_for_service(self, timeout_s: float = 3.0) -> bool:
        """True once a service answers (its API version)."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            code, _ = self.call(API_VERSION)
            if code == OK:
                return True
        return False

    def get_fsm_id(self) -> tuple[int, int | None]:
        code, data = self.call(GET_FSM_ID)
        return code, (json.loads(data).get("data") if code == OK and data else None)

    def set_fsm_id(self, fsm_id: int) -> int:
        return self.call(SET_FSM_ID, {"data": int(fsm_id)})[0]

    def set_velocity(self, vx: float, vy: float, wz: float, duration_s: float = 1.0) -> int:
        return self.call(SET_VELOCITY, {"velocity": [float(vx), float(vy), float(wz)], "duration": float(duration_s)})[0]

    def damp(self) -> int:
        return self.set_fsm_id(FSM_DAMP)

    def start(self) -> int:
        return self.set_fsm_id(FSM_START)


class MotionSwitcherClient:
    """Unitree's motion switcher: ``check_mode()`` -> (code, mode name or None; "" when released),
    ``release_mode()`` -> code."""

    def __init__(self, dp, timeout_s: float = 1.0):
        self.rpc = LocoClient(dp, MOTION_SWITCHER_SERVICE, timeout_s)

    def check_mode(self) -> tuple[int, str | None]:
        code, data = self.rpc.call(MS_CHECK_MODE)
        return code, (json.loads(data).get("name") if code == OK and data else None)

    def release_mode(self) -> int:
        return self.rpc.call(MS_RELEASE_MODE)[0]


class VelocityStreamer:
    """Keeps a velocity command alive: ``LocoClient.Move`` sends ``duration`` 1 s, so the
    command is re-sent every ``period_s`` (< 1 s) until changed or stopped."""

    def __init__(self, client: LocoClient, period_s: float = 0.2, duration_s: float = 1.0):
        if period_s >= duration_s:
            raise ValueError(f"period_s {period_s} must be shorter than duration_s {duration_s}, or the robot stops")
        self.client, self.period_s, self.duration_s = client, period_s, duration_s
        self.cmd = (0.0, 0.0, 0.0)
        self.errors = 0
        self.sent = 0
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, name="loco-velocity", daemon=True)
        self._th.start()

    def set(self, vx: float, vy: float, wz: float) -> None:
        self.cmd = (float(vx), float(vy), float(wz))

    def _run(self) -> None:
        while not self._stop.is_set():
            code = self.client.set_velocity(*self.cmd, self.duration_s)
            self.sent += 1
            self.errors += code != OK
            self._stop.wait(self.period_s)

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def stop(self) -> None:
        """Velocity 0, once, after the re-sending ends (a second call does nothing)."""
        if self._stop.is_set():
            return
        self.cmd = (0.0, 0.0, 0.0)
        self._stop.set()
        self._th.join(timeout=2.0)
        self.client.set_velocity(0.0, 0.0, 0.0, self.duration_s)


class RpcServer:
    """Answers one service's requests with ``handler(api_id, parameter: dict) -> (code, data)``.
    Non-blocking: ``poll()`` handles whatever arrived (call it from the server loop)."""

    def __init__(self, dp, service: str, handler: Callable[[int, dict], tuple[int, object]], api_version: str):
        req, resp = rpc_topics(service)
        self._r = DataReader(dp, Topic(dp, req, idl.Request_))
        self._w = DataWriter(dp, Topic(dp, resp, idl.Response_))
        self.handler = handler
        self.api_version = api_version
        self.handled = 0
        self.bad = 0

    def poll(self) -> int:
        n = 0
        for req in self._r.take(16):
            if isinstance(req, InvalidSample):  # a client went away (instance disposed): nothing to answer
                continue
            n += 1
            ident = req.header.identity
            if ident.api_id == API_VERSION:
                code, data = OK, self.api_version
            else:
                try:
                    param = json.loads(req.parameter) if req.parameter else {}
                    if not isinstance(param, dict):
                        raise ValueError("parameter must be a JSON object")
                    code, data = self.handler(int(ident.api_id), param)
                except (ValueError, TypeError, KeyError) as e:
                    self.bad += 1
                    code, data = ERR_PARAMETER, json.dumps({"error": str(e)})
            self.handled += 1
            if not req.header.policy.noreply:
                body = data if isinstance(data, str) else json.dumps(data)
                self._w.write(idl.Response_(idl.ResponseHeader_(idl.RequestIdentity_(ident.id, ident.api_id),
                                                                idl.ResponseStatus_(code)), body, []))
        return n
