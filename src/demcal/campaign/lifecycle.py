"""How a campaign process stops: SIGINT, SIGTERM and SIGHUP end it cleanly.

``demcal calibrate`` runs the campaign inside :func:`stop_signals`: each of these signals
raises :class:`Interrupted` (a :class:`KeyboardInterrupt`) in the main thread, so the
workflow records the results already back, marks the runs in flight ``interrupted`` in
the store, and the command stops its workers and says how to resume. SIGKILL cannot be
caught: there the workers end by themselves (:mod:`demcal.campaign.executors`) and the
next campaign on the store marks what was left ``running`` as interrupted
(:meth:`demcal.campaign.store.Store.lock`).
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

#: the signals that stop a campaign cleanly (SIGHUP: the terminal went away)
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived; ``signum`` says which (exit status 128 + signum)."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def _raise(signum, frame):
    raise Interrupted(signum)


@contextmanager
def stop_signals(signals=STOP_SIGNALS):
    """Within the block, each of ``signals`` raises :class:`Interrupted` in the main thread."""
    old = {}
    try:
        for s in signals:
            old[s] = signal.signal(s, _raise)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextmanager
def deferred_signals(signals=STOP_SIGNALS):
    """Within the block, ``signals`` are ignored: a second Ctrl-C does not cut short the
    clean-up that the first one started (stopping workers, marking runs)."""
    old = {}
    try:
        for s in signals:
            old[s] = signal.signal(s, signal.SIG_IGN)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
