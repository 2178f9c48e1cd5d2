"""The browser view's scene: a viser server drawing the robot, the KB's objects and a panel.

The robot is its URDF with its meshes (``sim/robot/``, the file Pinocchio and PyBullet load)
through viser's URDF loader, on its base pose from the KB. Objects are the simulator's own
primitive parts (:func:`care_kb.sim.objects.plan_bodies`, so the view and the physics cannot
disagree on a shape), each object a scene node moved to its pose every frame. A container the
KB gives a fill level for (``care:volume`` of its class's ``care:capacity``) gets a blue
column of that height; without those literals nothing is drawn. The commanded hand frame is
drawn small and orange, the executed one larger and blue. The panel names the objects, the
active activity and phase, the intention posterior as labelled bars and the candidate actions.
"""

from __future__ import annotations

import contextlib
import html
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from care_kb.geometry import pose_to_xyz_quat
from care_kb.kb import CARE, KnowledgeBase
from care_kb.paths import robot_dir
from care_kb.sim.bodies import mesh_path
from care_kb.sim.camera import user_seat
from care_kb.sim.objects import plan_bodies
from care_kb.sim.parts import Part, grip_parts
from care_kb.sim.scene import PEDESTAL_RGBA, PEDESTAL_SIZE

from .frame import Pose, ViewFrame

URDF_FILE = "iiwa_hand.urdf"
COMMANDED_RGB = (255, 140, 0)
EXECUTED_RGB = (30, 110, 230)
WATER_RGB = (60, 140, 255)
CAMERA_BACK = 1.8
"""How much farther back than the person's eye the browser's camera starts (more of the scene)."""
PANEL_TOP = 6
"""How many posterior entries and candidates the panel lists."""


def wxyz(q_xyzw: tuple[float, float, float, float] | np.ndarray) -> tuple[float, float, float, float]:
    """viser's quaternion order ``[w, x, y, z]`` from the project's ``[x, y, z, w]``."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return (w, x, y, z)


def _xyz(v: Any) -> tuple[float, float, float]:
    """Plain floats for viser's messages (numpy scalars break its client)."""
    return (float(v[0]), float(v[1]), float(v[2]))


def _rgb(rgba: tuple[float, float, float, float]) -> tuple[int, int, int]:
    return (round(rgba[0] * 255), round(rgba[1] * 255), round(rgba[2] * 255))


def _add_part(server: Any, name: str, part: Part) -> None:
    p, q = pose_to_xyz_quat(part.pose)
    pose = {"position": tuple(float(v) for v in p), "wxyz": wxyz(q)}
    opacity = part.rgba[3] if part.rgba[3] < 1.0 else None
    if part.kind == "box":
        server.scene.add_box(name, color=_rgb(part.rgba), dimensions=part.size, opacity=opacity, **pose)
    elif part.kind == "cylinder":
        server.scene.add_cylinder(name, radius=part.size[0], height=part.size[2], color=_rgb(part.rgba),
                                  opacity=opacity, **pose)
    else:
        import trimesh

        mesh: Any = trimesh.load(mesh_path(part.mesh or ""), force="mesh")
        mesh.apply_scale(part.size)
        server.scene.add_mesh_simple(name, vertices=np.asarray(mesh.vertices, dtype=np.float32),
                                     faces=np.asarray(mesh.faces, dtype=np.uint32),
                                     color=_rgb(part.rgba), opacity=opacity, **pose)


def bar(label: str, value: float, text: str, rgb: str = "#1e6ee6") -> str:
    """One labelled horizontal bar (0–1) of the panel, as HTML."""
    width = round(min(max(value, 0.0), 1.0) * 100, 1)
    return (f'<div style="margin:2px 0;font:12px sans-serif">'
            f'<div style="display:flex;justify-content:space-between"><span>{html.escape(label)}</span>'
            f'<span>{html.escape(text)}</span></div>'
            f'<div style="background:#ddd;height:6px"><div style="background:{rgb};height:6px;'
            f'width:{width}%"></div></div></div>')


def panel_html(frame: ViewFrame, objects: list[str], note: str = "") -> str:
    """The panel's text: what drives, time, activity and phase, the posterior as bars, the goal
    posterior (a session given goals), the candidates, and every object by name (with its fill
    where the KB has one)."""
    parts = []
    if note:
        parts.append(f'<p style="font:12px sans-serif;color:#a35">{html.escape(note)}</p>')
    activity = html.escape(frame.activity or "none")
    phase = f"phase {frame.phase} {html.escape(frame.phase_label)}" if frame.activity else ""
    parts.append(f'<p style="font:13px sans-serif"><b>t = {frame.t:.2f} s</b><br>'
                 f'activity: <b id="activity">{activity}</b> {phase}<br>'
                 f'assistance α = {frame.assistance:.2f}'
                 f'{"<br>holding " + html.escape(frame.held) if frame.held else ""}</p>')
    if frame.out_of_reach:
        parts.append(f'<p id="out-of-reach" style="font:bold 12px sans-serif;color:#a35">out of reach, '
                     f'yours to move: {html.escape(frame.out_of_reach)}</p>')
    if frame.posterior:
        parts.append('<p style="font:bold 12px sans-serif;margin:4px 0">intention posterior</p>')
        parts += [bar(a, p, f"{p:.2f}") for a, p in frame.posterior[:PANEL_TOP]]
    if frame.goals:
        parts.append('<p style="font:bold 12px sans-serif;margin:4px 0">goal posterior</p>')
        parts += [bar(g, p, f"{p:.2f}", "#7a5cc8") for g, p in frame.goals[:PANEL_TOP]]
    if frame.candidates:
        parts.append('<p style="font:bold 12px sans-serif;margin:4px 0">candidate actions</p><ul '
                     'style="font:12px sans-serif;margin:0;padding-left:16px">')
        parts += [f"<li>{html.escape(a)} — {d:.2f} m</li>" for a, d in frame.candidates[:PANEL_TOP]]
        parts.append("</ul>")
    parts.append('<p style="font:bold 12px sans-serif;margin:4px 0">objects</p>')
    for name in objects:
        if name in frame.fill:
            parts.append(bar(name, frame.fill[name], f"{frame.fill[name] * 100:.0f} % full", "#3c8cff"))
        else:
            parts.append(f'<div style="font:12px sans-serif" class="object">{html.escape(name)}</div>')
    return "".join(parts)


@dataclass(frozen=True)
class ObjectSpec:
    """One object as the view draws it: its visible parts (in its KB frame) and, for a
    container with a capacity, the radius and height of its water column."""

    name: str
    parts: tuple[Part, ...]
    fill: tuple[float, float] | None = None


@dataclass(frozen=True)
class SceneSpec:
    """What the view needs of a world, as plain data (it crosses to the view's process)."""

    base: np.ndarray
    objects: tuple[ObjectSpec, ...]


def scene_spec(kb: KnowledgeBase) -> SceneSpec:
    """The robot's base pose and every simulated object's parts, read from the KB."""
    manipulator = kb.instances(CARE.Manipulator)[0]
    objects = []
    for plan in plan_bodies(kb):
        for model in plan.objects:
            parts = grip_parts(plan.spec, model.link) if model.link < 0 else model.grip
            name = model.name
            fill = None
            if kb.is_a(name, CARE.Container) and kb.value(name, CARE.capacity) is not None:
                fill = (kb.number(name, CARE.radius, 0.04) * 0.85, kb.number(name, CARE.height, 0.1))
            objects.append(ObjectSpec(name, tuple(p for p in parts if p.visible), fill))
    objects.sort(key=lambda o: o.name)
    return SceneSpec(np.array(kb.pose(manipulator), dtype=float), tuple(objects))


def _top(parts: tuple[Part, ...]) -> float:
    """The height of an object's highest part above its frame (where its label goes)."""
    return max((float(p.pose[2, 3] + p.half_extents()[2]) for p in parts), default=0.0)


class SceneView:
    """A viser server showing one world; :meth:`show` draws a :class:`ViewFrame`."""

    def __init__(self, spec: SceneSpec, *, host: str = "127.0.0.1", port: int = 8080,
                 title: str = "CARE-KB", note: str = "") -> None:
        import viser
        from viser.extras import ViserUrdf

        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its URL panel on stdout
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(titlebar_content=None, control_width="large")
        self.note = note
        server = self.server
        server.scene.set_up_direction("+z")
        base = spec.base
        base_p, base_q = pose_to_xyz_quat(base)
        seat = user_seat(base)  # the browser opens on the scene from behind the person's eyes
        eye, target = np.asarray(seat.eye), np.asarray(seat.target)
        server.initial_camera.position = _xyz(target + CAMERA_BACK * (eye - target))
        server.initial_camera.look_at = _xyz(target)
        height = float(base[2, 3])
        if height > 0.01:  # the pedestal the simulator stands the arm on
            server.scene.add_box("/pedestal", color=_rgb(PEDESTAL_RGBA), dimensions=(*PEDESTAL_SIZE, height),
                                 position=(float(base[0, 3]), float(base[1, 3]), height / 2))
        server.scene.add_frame("/robot", show_axes=False, position=_xyz(base_p), wxyz=wxyz(base_q))
        self.robot = ViserUrdf(server, Path(robot_dir()) / URDF_FILE, root_node_name="/robot")
        self._joints = len(self.robot.get_actuated_joint_names())
        self._q: tuple[float, ...] = ()
        server.scene.add_grid("/floor", width=4.0, height=4.0, cell_size=0.25, position=(0.5, 0.0, 0.0))
        self.objects = [o.name for o in spec.objects]
        self._nodes: dict[str, Any] = {}
        self._fill_nodes: dict[str, Any] = {}
        for obj in spec.objects:
            self._nodes[obj.name] = server.scene.add_frame(f"/objects/{obj.name}", show_axes=False)
            for i, part in enumerate(obj.parts):
                _add_part(server, f"/objects/{obj.name}/part{i}", part)
            server.scene.add_label(f"/objects/{obj.name}/label", obj.name,
                                   position=(0.0, 0.0, _top(obj.parts) + 0.02))
            if obj.fill is not None:  # a unit-height column, scaled to the fill
                radius, column = obj.fill
                node = server.scene.add_cylinder(f"/objects/{obj.name}/fill", radius=radius, height=1.0,
                                                 color=WATER_RGB, opacity=0.8, visible=False)
                self._fill_nodes[obj.name] = (node, column)
        self._commanded = server.scene.add_frame("/commanded", axes_length=0.06, axes_radius=0.003)
        server.scene.add_icosphere("/commanded/dot", radius=0.012, color=COMMANDED_RGB)
        self._executed = server.scene.add_frame("/executed", axes_length=0.1, axes_radius=0.005)
        server.scene.add_icosphere("/executed/dot", radius=0.016, color=EXECUTED_RGB, opacity=0.6)
        with server.gui.add_folder(title):
            self.panel = server.gui.add_html("")
        self._last_panel = ""

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.port}/"

    def show(self, frame: ViewFrame) -> None:
        """Draw ``frame``: joints, object poses, fill columns, hand frames and the panel."""
        with self.server.atomic():
            q = list(frame.q[:7]) + [0.0] * max(0, 7 - len(frame.q))
            half = 0.025 if frame.opening is None else frame.opening / 2.0
            cfg = tuple(q + [half, half])[: self._joints]
            if cfg != self._q:  # the URDF's forward kinematics is the costliest part of a frame
                self.robot.update_cfg(np.array(cfg))
                self._q = cfg
            for name, (p, quat) in frame.objects.items():
                node = self._nodes.get(name)
                if node is not None:
                    node.position, node.wxyz = p, wxyz(quat)
            for name, (node, height) in self._fill_nodes.items():
                level = frame.fill.get(name)
                node.visible = level is not None and level > 0.0
                if level:
                    h = max(level * height, 1e-3)
                    node.scale = (1.0, 1.0, h)
                    node.position = (0.0, 0.0, h / 2.0)
            self._place(self._commanded, frame.commanded)
            self._place(self._executed, frame.executed)
        content = panel_html(frame, self.objects, self.note)
        if content != self._last_panel:
            self.panel.content = content
            self._last_panel = content

    @staticmethod
    def _place(node: Any, pose: Pose) -> None:
        node.position, node.wxyz = pose[0], wxyz(pose[1])

    def close(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
