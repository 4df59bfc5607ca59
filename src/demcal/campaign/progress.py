"""Campaign progress on stderr: per stage, per simulation, time left.

Plain text lines (no terminal control codes, so logs stay readable):

    [screening] 14/24 runs (10 reused, 3 computed, 1 failed) | running: a1b2c3 0.84/2.0 s ...
    | stage ~2m10s left | campaign ~9m left

Running simulations report their simulated time through a
:class:`demcal.campaign.tasks.ProgressFile` each; this reporter polls that folder from
a background thread in the main process (the only process that writes anything
shared). Time left = runs still to compute x mean wall time per computed run / workers.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path


def _fmt_s(s: float) -> str:
    s = max(0.0, float(s))
    if s < 90:
        return f"{s:.0f}s"
    if s < 5400:
        return f"{s // 60:.0f}m{s % 60:02.0f}s"
    return f"{s // 3600:.0f}h{(s % 3600) // 60:02.0f}m"


class CampaignProgress:
    """The campaign's progress lines: per stage, per run, time left (one simulation's own
    lines are the virtual tests' ``Progress``). ``stream=None`` silences it (tests)."""

    def __init__(self, progress_dir: str | os.PathLike, workers: int = 1, stream=sys.stderr,
                 interval: float = 10.0):
        self.dir = Path(progress_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.workers = max(1, int(workers))
        self.stream = stream
        self.interval = interval
        self.stage = ""
        self.total = self.done = self.reused = self.failed = self.computed = 0
        self.planned_left = 0  # runs of later stages not yet designed (an estimate)
        self.running: dict[str, str] = {}  # hash -> label
        self.wall: list[float] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.t0 = time.monotonic()

    # ------------------------------------------------------------------ output
    def say(self, text: str) -> None:
        if self.stream is not None:
            print(text, file=self.stream, flush=True)

    def start_stage(self, name: str, total: int, reused: int, planned_left: int = 0) -> None:
        with self._lock:
            self.stage, self.total, self.reused = name, total, reused
            self.done, self.failed, self.computed = reused, 0, 0
            self.planned_left = planned_left
            self.running.clear()
        self.say(
            f"== {name}: {total} simulations, {reused} reused from the store, "
            f"{total - reused} to compute"
        )
        if self._thread is None and self.stream is not None:
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()

    def submitted(self, h: str, label: str) -> None:
        with self._lock:
            self.running[h] = label

    def finished(self, h: str, label: str, result: dict) -> None:
        with self._lock:
            self.running.pop(h, None)
            self.done += 1
            if result.get("status") == "done":
                self.computed += 1
                if result.get("wall_s"):
                    self.wall.append(float(result["wall_s"]))
            else:
                self.failed += 1
        state = "done" if result.get("status") == "done" else "FAILED"
        self.say(f"   {label} {state} in {_fmt_s(result.get('wall_s') or 0)} | {self.line()}")

    def line(self) -> str:
        with self._lock:
            parts = [
                f"[{self.stage}] {self.done}/{self.total} runs ({self.reused} reused, "
                f"{self.computed} computed, {self.failed} failed)"
            ]
            run = []
            for h, label in list(self.running.items())[: self.workers]:
                info = self._read(h)
                if info and "t" in info:
                    end = f"/{info['t_end']:.2g}" if "t_end" in info else ""
                    extra = f" {info['n_bodies']} grains" if "n_bodies" in info else ""
                    run.append(f"{label} {info['t']:.3g}{end} s{extra}")
                else:
                    run.append(f"{label} starting")
            if run:
                parts.append("running: " + ", ".join(run))
            if self.wall:
                per = sum(self.wall) / len(self.wall)
                left = self.total - self.done
                parts.append(f"stage ~{_fmt_s(left * per / self.workers)} left")
                parts.append(
                    f"campaign ~{_fmt_s((left + self.planned_left) * per / self.workers)} left"
                )
            parts.append(f"elapsed {_fmt_s(time.monotonic() - self.t0)}")
            return " | ".join(parts)

    def _read(self, h: str) -> dict | None:
        try:
            with open(self.dir / f"{h}.json") as fh:
                return json.load(fh)
        except (OSError, ValueError):
            return None

    def path_for(self, h: str) -> str:
        return str(self.dir / f"{h}.json")

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            if self.running:
                self.say("   " + self.line())

    def close(self) -> None:
        self._stop.set()
