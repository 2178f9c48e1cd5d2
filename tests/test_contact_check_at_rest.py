"""The contact check measures a held brake once: at rest, the pose a stop would end at is the
step's own, and measuring it again (the arm put there and back) gives the same contacts."""

from __future__ import annotations

from typing import Any

from care_kb.control.session import Session


def test_a_held_brake_at_rest_is_measured_once_with_the_same_result() -> None:
    with Session.from_scene("wiping", mode="direct") as s:
        down = [0.0, 0.0, -0.2, 0.0, 0.0, 0.0]
        for _ in range(600):  # onto the table until the hold has braked the arm to rest
            report = s.step(down, 0.01)
            if any(e["kind"] == "contact_hold" for e in report.events) and not any(s.controller.qd):
                break
        c = s.controller
        assert not any(c.qd), "the arm never came to rest in a contact hold"
        real = c.contacts.depths
        calls: list[Any] = []

        def counted(*args: Any, **kwargs: Any) -> Any:
            found = real(*args, **kwargs)
            calls.append(found)
            return found

        c.contacts.depths = counted  # type: ignore[method-assign]
        report = s.step(down, 0.01)
        assert any(e["kind"] == "contact_hold" for e in report.events)
        # the IK's step at its pose and its stop's, then the brake (at rest) once: was twice
        assert len(calls) == 3
        assert c.contacts.near(c.sim.bound, 0.005)  # resting at the table (short of pressing it)
        # what a second measurement at the rest pose would have given: the same
        c.sim.set_joint_targets(c.q)
        assert real(c._may_touch(), c.sim.bound, c._graspable) == calls[-1]
