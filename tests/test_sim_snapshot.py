"""Snapshots from the user's seat: PNG files (stdlib), the right size, objects where the KB says."""

from __future__ import annotations

import json
import struct
import zlib

import numpy as np
import pytest

from care_kb.cli.main import main
from care_kb.kb import CARE, KnowledgeBase
from care_kb.sim import Executor, decode_png, encode_png, read_png, user_seat, write_png
from care_kb.sim._bullet import p

SCENES = ["breakfast", "drawer", "pouring", "two_cups", "wiping"]


def test_png_round_trip(tmp_path) -> None:
    rng = np.random.default_rng(0)
    for channels in (3, 4):
        img = rng.integers(0, 256, size=(7, 11, channels), dtype=np.uint8)
        data = encode_png(img)
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
        assert np.array_equal(decode_png(data), img)
    path = write_png(tmp_path / "a.png", img)
    assert np.array_equal(read_png(path), img)
    assert [f.name for f in tmp_path.iterdir()] == ["a.png"]  # no temporary file left


def test_png_decoder_checks_crcs_and_undoes_filters() -> None:
    img = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 7
    data = bytearray(encode_png(img))
    data[-20] ^= 0xFF  # inside IDAT
    with pytest.raises(ValueError):
        decode_png(bytes(data))
    # the same image with the Sub (1) and Up (2) filters, as other encoders write it
    raw = img.reshape(2, 9).astype(np.int32)
    sub = np.concatenate([[1], raw[0, :3], (raw[0, 3:] - raw[0, :-3]) & 0xFF])
    up = np.concatenate([[2], (raw[1] - raw[0]) & 0xFF])
    idat = zlib.compress(bytes(np.concatenate([sub, up]).astype(np.uint8)))
    good = encode_png(img)
    head = good[: good.index(b"IDAT") - 4]
    chunk = struct.pack(">I", len(idat)) + b"IDAT" + idat + struct.pack(">I", zlib.crc32(b"IDAT" + idat))
    tail = good[good.index(b"IEND") - 4:]
    assert np.array_equal(decode_png(head + chunk + tail), img)


def test_bad_images_are_refused() -> None:
    with pytest.raises(ValueError, match="H×W×3"):
        encode_png(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="not a PNG"):
        decode_png(b"GIF89a")


def project(sim: Executor, point: np.ndarray, width: int, height: int) -> tuple[int, int]:
    """Pixel (column, row) of a world point in the user's-seat image."""
    cam = sim.camera()
    view = np.array(p.computeViewMatrix(cam.eye, cam.target, cam.up)).reshape(4, 4).T
    proj = np.array(p.computeProjectionMatrixFOV(cam.fov, width / height, cam.near, cam.far)
                    ).reshape(4, 4).T
    clip = proj @ view @ np.append(point, 1.0)
    ndc = clip[:3] / clip[3]
    return int((ndc[0] + 1) / 2 * width), int((1 - ndc[1]) / 2 * height)


def test_snapshot_shows_the_objects_where_the_kb_says(tmp_path) -> None:
    kb = KnowledgeBase.from_scene("pouring")
    with Executor(kb) as sim:
        path = sim.snapshot(tmp_path / "pouring.png")
        img = read_png(path)
        assert img.shape == (480, 640, 3)
        assert img.std() > 20 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        # the bottle's middle is green, the bowl's far wall red, the desk top wood-brown
        middle = kb.pose("bottle")[:3, 3] + [0, 0, kb.number("bottle", CARE.height) / 2]
        u, v = project(sim, middle, 640, 480)
        r, g, b = img[v, u].astype(int)
        assert g > r + 30 and g > b + 30, (u, v, img[v, u])
        wall = kb.pose("bowl")[:3, 3] + [0.0, kb.number("bowl", CARE.radius) - 0.003, 0.05]
        u, v = project(sim, wall, 640, 480)
        r, g, b = img[v, u].astype(int)
        assert r > g + 40 and r > b + 40, (u, v, img[v, u])
        top = kb.pose("desk")[:3, 3] + [0.55, 0.45, 0.72]
        u, v = project(sim, top, 640, 480)
        r, g, b = img[v, u].astype(int)
        assert r > b + 30 and 0.5 < g / r < 0.95, (u, v, img[v, u])


@pytest.mark.parametrize("scene", SCENES)
def test_every_scene_renders(scene: str, tmp_path) -> None:
    with Executor(KnowledgeBase.from_scene(scene)) as sim:
        img = read_png(sim.snapshot(tmp_path / f"{scene}.png", width=320, height=200))
    assert img.shape == (200, 320, 3)
    assert img.std() > 20


def test_the_seat_is_beside_the_pedestal_and_follows_the_base() -> None:
    base = np.eye(4)
    base[:3, 3] = [0.0, 0.0, 0.6]
    cam = user_seat(base)
    assert cam.eye == pytest.approx((-0.35, -0.60, 1.35))
    assert cam.target == pytest.approx((0.60, 0.05, 0.80))
    turned = np.array([[0, -1, 0, 1.0], [1, 0, 0, 2.0], [0, 0, 1, 0.6], [0, 0, 0, 1]])
    cam = user_seat(turned)  # a quarter turn: the user turns with the robot
    assert cam.eye == pytest.approx((1.60, 1.65, 1.35))


# ------------------------------------------------------------------------------- the CLI
def test_cli_snapshot(tmp_path, capsys) -> None:
    out = tmp_path / "view.png"
    assert main(["sim", "snapshot", "--scene", "wiping", str(out), "--width", "160",
                 "--height", "120"]) == 0
    assert read_png(out).shape == (120, 160, 3)
    assert capsys.readouterr().out.strip() == str(out.resolve())


def test_cli_snapshot_json_and_world_file(tmp_path, capsys) -> None:
    world = tmp_path / "w.ttl"
    KnowledgeBase.from_scene("drawer").save(world)
    out = tmp_path / "w.png"
    assert main(["sim", "snapshot", "--world", str(world), str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["path"] == str(out.resolve()) and report["width"] == 640
    assert report["objects"] == ["drawer", "nightstand"]
    assert report["camera"]["eye"] == pytest.approx([-0.35, -0.6, 1.35])


@pytest.mark.parametrize("args, message", [
    (["--world", "/no/such/world.ttl", "OUT"], "no such world file"),
    (["--scene", "kitchen", "OUT"], "unknown scene 'kitchen'"),
    (["/no/such/dir/x.png"], "does not exist"),
    (["OUT.jpg"], "ending in .png"),
    (["OUT", "--width", "0"], "--width 0"),
])
def test_cli_snapshot_errors(args, message, tmp_path, capsys) -> None:
    args = [a.replace("OUT", str(tmp_path / "out")) if a.startswith("OUT") else a for a in args]
    args = [a + ".png" if a == str(tmp_path / "out") else a for a in args]
    assert main(["sim", "snapshot", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # nothing written
