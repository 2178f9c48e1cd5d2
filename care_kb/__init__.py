"""CARE-KB: shared-autonomy teleoperation of assistive robot arms on an RDF knowledge base."""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"
__all__ = ["Session", "StepReport"]


def __getattr__(name: str) -> Any:
    # Lazy: `import care_kb` must not start PyBullet or Pinocchio for a CLI query.
    if name in __all__:
        from care_kb import control

        return getattr(control, name)
    raise AttributeError(f"module 'care_kb' has no attribute {name!r}")
