"""Loop timing: every control loop records its period; ``summary`` gives rate, jitter and
overruns, and ``warning`` says when the loop runs below its target rate."""

from __future__ import annotations

import os
import sys
import time

import numpy as np


class LoopTimer:
    def __init__(self, name: str, target_hz: float, keep: int = 30000):  # 60 s at 500 Hz
        self.name = name
        self.target_hz = target_hz
        self._t: list[float] = []
        self._keep = keep
        self.ticks = 0

    def tick(self, now: float | None = None) -> None:
        self._t.append(time.perf_counter() if now is None else now)
        if len(self._t) > self._keep:
            del self._t[: len(self._t) - self._keep]
        self.ticks += 1

    def summary(self) -> dict:
        if len(self._t) < 3:
            return {"loop": self.name, "target_hz": self.target_hz, "ticks": self.ticks, "rate_hz": 0.0}
        p = np.diff(self._t) * 1e3
        target_ms = 1e3 / self.target_hz
        return {"loop": self.name, "target_hz": self.target_hz, "ticks": self.ticks,
                "rate_hz": round(1e3 / float(p.mean()), 1),
                "period_ms_mean": round(float(p.mean()), 3), "period_ms_p50": round(float(np.median(p)), 3),
                "period_ms_p99": round(float(np.percentile(p, 99)), 3), "period_ms_max": round(float(p.max()), 3),
                "jitter_ms_std": round(float(p.std()), 3),
                "overruns": int(np.sum(p > 1.5 * target_ms))}

    def warning(self, tolerance: float = 0.95) -> str | None:
        s = self.summary()
        if s["rate_hz"] and s["rate_hz"] < tolerance * self.target_hz:
            return (f"{self.name}: {s['rate_hz']:.0f} Hz, below the {self.target_hz:.0f} Hz target "
                    f"(p99 period {s['period_ms_p99']} ms, {s['overruns']} overruns)")
        return None


class Pacer:
    """Hold a loop to a wall-clock rate: ``wait()`` sleeps until the next deadline. A loop that
    falls more than ``max_lag`` periods behind restarts its schedule instead of bursting."""

    def __init__(self, hz: float, max_lag: int = 5):
        self.period = 1.0 / hz
        self.next = time.perf_counter() + self.period
        self.max_lag = max_lag
        self.late = 0

    def wait(self) -> None:
        now = time.perf_counter()
        if now < self.next:
            time.sleep(self.next - now)
        elif now - self.next > self.max_lag * self.period:
            self.late += 1
            self.next = now
        self.next += self.period


def check_rt_priority(priority: int) -> int:
    """``--rt-priority``: 1-99, or 0 for the normal scheduler."""
    if not 0 <= priority <= 99:
        raise ValueError(f"--rt-priority: must be 1-99 (0: the normal scheduler), got {priority}")
    return priority


def realtime_priority(priority: int) -> str:
    """Put the calling thread under SCHED_FIFO at ``priority`` (1-99), as a robot's control loop runs; 0 leaves the
    normal scheduler. Needs CAP_SYS_NICE (or root): without it the thread stays where it was, a warning says so, and
    so does the returned text. Returns the scheduler the thread runs under."""
    if check_rt_priority(priority) == 0:
        return "normal"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        text = f"normal (SCHED_FIFO {priority} refused: needs CAP_SYS_NICE or root)"
        print(f"WARNING the control loop runs under the {text}", file=sys.stderr, flush=True)
        return text
    return f"SCHED_FIFO {priority}"
