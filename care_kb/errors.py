"""Errors a user can cause: reported as one clear line, with a non-zero exit code."""

from __future__ import annotations


class UserError(Exception):
    """Bad input: the message names what was wrong and what was expected."""

    exit_code = 2


class ValidationError(UserError):
    """A change or a file that violates the ontology's SHACL shapes."""

    def __init__(self, message: str, violations: list[str] | None = None) -> None:
        self.violations = violations or []
        detail = "".join(f"\n  - {v}" for v in self.violations)
        super().__init__(message + detail)
