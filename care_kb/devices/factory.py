"""``open_device(spec, **options)``: the ``--input`` argument of teleop, as a device.

Specs: ``auto``, ``keyboard``, ``spacemouse``, ``lsl``, ``scripted``, ``replay:FILE``.
``auto`` picks the SpaceMouse if one is found, else the keyboard if there is a GUI (``gui=True``
with a ``physics_client``) or stdin is a terminal, else the scripted operator.

Options are passed to the chosen device's constructor; each device takes only those it
understands (so the caller can pass ``seed=…, subgoals=…, physics_client=…`` whatever the
spec), but an option that *no* device understands is a ``UserError`` (a typo is not ignored).
"""

from __future__ import annotations

import inspect
import os
import sys
from typing import Any

from care_kb.errors import UserError

from .base import InputDevice

DEVICE_SPECS: tuple[str, ...] = ("auto", "keyboard", "spacemouse", "lsl", "scripted", "replay:FILE")
"""The valid ``--input`` values."""


def _device_classes() -> dict[str, type[InputDevice]]:
    from .keyboard import KeyboardDevice
    from .lsl import LslDevice
    from .replay import ReplayDevice
    from .scripted import ScriptedOperator
    from .spacemouse import SpaceMouseDevice

    return {
        "keyboard": KeyboardDevice,
        "spacemouse": SpaceMouseDevice,
        "lsl": LslDevice,
        "scripted": ScriptedOperator,
        "replay": ReplayDevice,
    }


def _accepted(cls: type[InputDevice]) -> set[str]:
    params = inspect.signature(cls.__init__).parameters.values()
    names = {p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)} - {"self"}
    if cls.__name__ == "ScriptedOperator":  # its **param_overrides are OperatorParams fields
        from .scripted import OperatorParams

        names |= set(vars(OperatorParams()))
    return names


def _build(kind: str, cls: type[InputDevice], options: dict[str, Any], **fixed: Any) -> InputDevice:
    accepted = _accepted(cls)
    kwargs = {k: v for k, v in options.items() if k in accepted}
    kwargs.update(fixed)
    return cls(**kwargs)


def _has_terminal() -> bool:
    try:
        return os.isatty(sys.stdin.fileno())
    except (OSError, ValueError, AttributeError):  # no stdin, or a replaced one (pytest)
        return False


def open_device(spec: str, **options: Any) -> InputDevice:
    """The input device for ``spec`` (see the module docstring); ``UserError`` for an unknown
    spec (listing the valid ones), an unknown option, or a device that cannot open."""
    classes = _device_classes()
    known = set().union(*(_accepted(c) for c in classes.values()))
    unknown = sorted(set(options) - known)
    if unknown:
        raise UserError(f"input device: unknown option(s) {unknown}; expected among {sorted(known)}")
    text = spec.strip()
    kind, _, arg = text.partition(":")
    kind = kind.lower()
    if kind == "replay":
        if not arg:
            raise UserError("input 'replay' needs a file: replay:FILE (a JSON-Lines log written by --log)")
        return _build(kind, classes["replay"], options, path=arg)
    if arg or (kind not in classes and kind != "auto"):
        raise UserError(f"unknown input {spec!r}; expected one of: {', '.join(DEVICE_SPECS)}")
    if kind == "auto":
        try:
            return _build("spacemouse", classes["spacemouse"], options)
        except UserError:
            pass
        gui = bool(options.get("gui")) and options.get("physics_client") is not None
        if gui or _has_terminal():
            return _build("keyboard", classes["keyboard"], options, gui=gui)
        return _build("scripted", classes["scripted"], options)
    return _build(kind, classes[kind], options)
