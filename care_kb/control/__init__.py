"""The shared-autonomy controller, its safety layer and the Session API."""

from care_kb.control.report import StepReport
from care_kb.control.session import Session

__all__ = ["Session", "StepReport"]
