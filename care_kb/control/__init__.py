"""The shared-autonomy controller, its safety layer and the Session API.

``Session`` and ``StepReport`` load lazily: ``care_kb.control.safety`` (pure numpy) must import
without PyBullet or Pinocchio.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Session", "StepReport"]


def __getattr__(name: str) -> Any:
    if name == "Session":
        from care_kb.control.session import Session

        return Session
    if name == "StepReport":
        from care_kb.control.report import StepReport

        return StepReport
    raise AttributeError(f"module 'care_kb.control' has no attribute {name!r}")
