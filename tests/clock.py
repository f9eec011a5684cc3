"""The tests' one fake clock: a monotonic clock that moves only when the test says so."""

from __future__ import annotations


class FakeClock:
    """``clock()`` returns ``t`` (seconds); ``advance(dt_s)`` moves it (so does setting ``t``)."""

    def __init__(self, start_s: float = 100.0) -> None:
        self.t = start_s

    def __call__(self) -> float:
        return self.t

    def advance(self, dt_s: float) -> None:
        self.t += dt_s
