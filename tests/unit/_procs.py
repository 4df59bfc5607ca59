"""Processes seen through /proc (Linux): children of a process, and whether one still runs."""

from __future__ import annotations

import os
import signal
import time


def _stat(pid: int) -> list[str] | None:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            text = fh.read()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()  # state, ppid, ...


def descendants(pid: int) -> list[int]:
    """Every living process below ``pid`` (children, their children, ...)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (st := _stat(int(d))) is not None and st[0] != "Z":
            parent[int(d)] = int(st[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


def alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def wait_gone(pids, timeout: float) -> list[int]:
    """The pids still alive after ``timeout`` seconds (empty once all are gone)."""
    t0 = time.monotonic()
    left = [p for p in pids if alive(p)]
    while left and time.monotonic() - t0 < timeout:
        time.sleep(0.1)
        left = [p for p in left if alive(p)]
    return left


def kill_all(pids) -> None:
    """Clean up after a failed test: never leave a process behind."""
    for p in pids:
        try:
            os.kill(p, signal.SIGKILL)
        except OSError:
            pass
