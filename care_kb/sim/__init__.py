"""The PyBullet executor (docs/architecture.md: sim layer): the KB's world simulated, the robot driven.

Modules, one concept each: :mod:`~care_kb.sim.parts` (what bodies are made of),
:mod:`~care_kb.sim.bodies` (PyBullet bodies and their frames), :mod:`~care_kb.sim.objects`
(each KB class's shape and frame convention), :mod:`~care_kb.sim.articulation` (drawer slides
and door hinges), :mod:`~care_kb.sim.arm` (the robot body), :mod:`~care_kb.sim.scene` (the whole
scene from a KB), :mod:`~care_kb.sim.skills` (bind and release), :mod:`~care_kb.sim.camera`
and :mod:`~care_kb.sim.png` (the user's view as a PNG), :mod:`~care_kb.sim.executor` (the
facade the controller drives).
"""

from care_kb.sim.arm import HOME_Q
from care_kb.sim.articulation import Articulation
from care_kb.sim.camera import Camera, user_seat
from care_kb.sim.executor import Executor
from care_kb.sim.objects import register_builder, simulated_objects
from care_kb.sim.png import decode_png, encode_png, read_png, write_png
from care_kb.sim.scene import SimObject
from care_kb.sim.skills import Binding, Closure, finger_closure

__all__ = [
    "HOME_Q",
    "Articulation",
    "Binding",
    "Camera",
    "Closure",
    "Executor",
    "SimObject",
    "decode_png",
    "encode_png",
    "finger_closure",
    "read_png",
    "register_builder",
    "simulated_objects",
    "user_seat",
    "write_png",
]
