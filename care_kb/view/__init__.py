"""The live 3-D view in the browser (viser): the robot, the KB's objects, the hand frames and
what the controller infers, live from a running session or replayed from a ``--log`` file.

Its own layer, beside ``evaluation`` and above ``control``: teleop and the CLI import it,
nothing below does. viser serves its web client from its wheel; the server listens on
loopback unless told otherwise.
"""

from .frame import ViewFrame
from .live import VIEW_RATE, LiveView
from .replay import ReplayView, load_frames, world_for
from .scene import SceneSpec, SceneView, panel_html, scene_spec

__all__ = ["VIEW_RATE", "LiveView", "ReplayView", "SceneSpec", "SceneView", "ViewFrame", "load_frames",
           "panel_html", "scene_spec", "world_for"]
