"""How a run stops, stated once for the stack's runners and the simulator (neither imports the
other): the AS lead-in a run's time limit allows for, and Ctrl-C and SIGTERM as a request to
stop, which a runner's loop sees, brakes to rest where there is a car to stop, and still writes
its report and a readable log."""

from __future__ import annotations

import signal
import threading

AS_LEAD_IN_S = 6.0  # OFF -> READY -> 5 s -> GO: added to a run's time limit


class StopRequest:
    """While alive (a context manager), SIGINT and SIGTERM set :attr:`reason` (the first one's)
    and count in :attr:`count` instead of raising: a second one asks to stop at once. Outside
    the main thread, where signals cannot be caught, it does nothing."""

    def __init__(self) -> None:
        self.reason: str | None = None
        self.count = 0
        self._old: dict[int, object] = {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._set)
        return self

    def __exit__(self, *_: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    @property
    def at_once(self) -> bool:
        """Asked twice: stop now, without waiting for the car to come to rest."""
        return self.count > 1

    def _set(self, signum: int, _frame: object) -> None:
        self.count += 1
        if self.reason is None:
            self.reason = f"stopped by {signal.Signals(signum).name}"
