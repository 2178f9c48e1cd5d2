"""The registry of constraint functions that the ODB's constraints name by ``care:function``.

Three kinds, as thesis 4.3 describes them:

* geometric: ``f(context, args, commanded, current) -> frame`` — the new end-effector frame
  (4×4); the controller takes only the Cartesian axes in the constraint's range from it;
* phase shift: ``f(context, args) -> float`` — a test value compared with the threshold;
* end effector: ``f(context, args) -> list[Skill]`` — skills such as bind and release.

``context`` gives the functions the world (object poses, robot frames); ``args`` are the
constraint's references resolved against the objects bound to the action's parameters.

A function may also register a **preparer**, ``p(context, args) -> None``, that pays before
the control loop starts for what the function would otherwise compute on its first step (a
put-down's reachable-spot ring: 24 ms of IK; :meth:`ActivityRunner.prepare`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from care_kb.activity.model import ConstraintType


@dataclass
class ConstraintRegistry:
    """Name → function, per constraint kind. Adding a class that reuses names needs no Python."""

    functions: dict[tuple[ConstraintType, str], Callable[..., Any]] = field(default_factory=dict)
    preparers: dict[tuple[ConstraintType, str], Callable[..., None]] = field(default_factory=dict)

    def register(self, kind: ConstraintType, name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
            key = (kind, name)
            if key in self.functions and self.functions[key] is not fn:
                raise ValueError(f"{kind.value} function {name!r} is registered twice")
            self.functions[key] = fn
            return fn

        return decorate

    def geometric(self, name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        return self.register(ConstraintType.GEOMETRIC, name)

    def phase_shift(self, name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        return self.register(ConstraintType.PHASE_SHIFT, name)

    def end_effector(self, name: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
        return self.register(ConstraintType.END_EFFECTOR, name)

    def prepares(self, kind: ConstraintType, name: str
                 ) -> Callable[[Callable[..., None]], Callable[..., None]]:
        """Register the preparer of the ``kind`` function ``name`` (see the module docstring)."""
        def decorate(fn: Callable[..., None]) -> Callable[..., None]:
            if self.preparers.setdefault((kind, name), fn) is not fn:
                raise ValueError(f"{kind.value} function {name!r} has two preparers")
            return fn

        return decorate

    def preparer(self, kind: ConstraintType, name: str) -> Callable[..., None] | None:
        return self.preparers.get((kind, name))

    def get(self, kind: ConstraintType, name: str) -> Callable[..., Any]:
        try:
            return self.functions[(kind, name)]
        except KeyError:
            known = sorted(n for k, n in self.functions if k is kind)
            raise KeyError(f"no {kind.value} function {name!r}; registered: {', '.join(known)}") from None

    def has(self, kind: ConstraintType, name: str) -> bool:
        return (kind, name) in self.functions

    def names(self, kind: ConstraintType) -> list[str]:
        return sorted(n for k, n in self.functions if k is kind)


#: The registry the shipped constraint functions register with.
REGISTRY = ConstraintRegistry()
