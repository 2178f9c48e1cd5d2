"""The view's data without a browser: a log line gives the frame the live step gave, fill
levels come from the KB's care:volume and care:capacity (and nothing when they are absent),
the panel names what it must, the replay's bad input is one clear line, the sound cues."""

from __future__ import annotations

import json
import wave
from pathlib import Path

import numpy as np
import pytest
from rdflib import Literal

from care_kb.cli.main import main as care_kb
from care_kb.control.run import fill_levels, run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.errors import UserError
from care_kb.kb import CARE
from care_kb.sound import CUES, SAMPLE_RATE, CueWatcher, Speaker, samples, write_wav
from care_kb.view import ViewFrame, load_frames, panel_html


@pytest.fixture(scope="module")
def pour_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[ViewFrame]]:
    """A 9-second pour with the live frames taken at each step and its log."""
    log = tmp_path_factory.mktemp("view") / "run.jsonl"
    live: list[ViewFrame] = []
    with Session.from_scene("pouring") as session, log.open("w", encoding="utf-8") as stream:
        the_task = task("pour")
        run(session, the_task, ScriptedOperator(the_task.subgoals(session.world), seed=0), seconds=9.0,
            log=stream, on_step=lambda r: live.append(ViewFrame.from_step(r, session)))
    return log, live


def test_a_log_line_gives_the_frame_of_the_live_step(pour_run) -> None:
    log, live = pour_run
    frames, world = load_frames(log)
    assert world == "pouring" and len(frames) == len(live)
    for logged, seen in zip(frames[::50], live[::50], strict=True):
        assert logged.t == pytest.approx(seen.t)
        assert logged.activity == seen.activity and logged.phase == seen.phase
        assert np.allclose(logged.q, seen.q, atol=1e-6)
        assert set(logged.objects) == set(seen.objects) == {"bottle", "bowl", "desk"}
        for name in logged.objects:
            assert np.allclose(logged.objects[name][0], seen.objects[name][0], atol=1e-6)
        assert [a for a, _ in logged.posterior] == [a for a, _ in seen.posterior]


def test_the_bottle_moves_in_the_log_once_picked(pour_run) -> None:
    frames, _ = load_frames(pour_run[0])
    start = np.array(frames[0].objects["bottle"][0])
    end = np.array(frames[-1].objects["bottle"][0])
    assert frames[-1].held == "bottle"
    assert np.linalg.norm(end - start) > 0.02


def test_fill_levels_come_from_volume_and_capacity_and_are_absent_without_them() -> None:
    with Session.from_scene("pouring") as session:
        kb = session.world
        # the scene's bottle holds 0.35 L of its 0.70 L, the bowl nothing
        assert fill_levels(session) == {"bottle": pytest.approx(0.5), "bowl": 0.0}
        with kb.transaction(validate=False) as g:
            g.remove((kb.iri("bottle"), CARE.volume, None))
            g.add((kb.iri("bottle"), CARE.volume, Literal(0.00014)))
        assert fill_levels(session)["bottle"] == pytest.approx(0.2)
    with Session.from_scene("wiping") as session:
        assert fill_levels(session) == {}  # no container states a capacity: nothing is shown


def test_the_panel_names_objects_activity_posterior_and_fill() -> None:
    frame = ViewFrame(t=1.5, q=(0.0,) * 7, commanded=((0, 0, 0), (0, 0, 0, 1)),
                      executed=((0, 0, 0), (0, 0, 0, 1)), fill={"bowl": 0.25},
                      activity="(pour bottle bowl water robot_arm)", phase=2, phase_label="pour",
                      posterior=(("(pour bottle bowl water robot_arm)", 0.9), ("(place <x>)", 0.1)),
                      candidates=(("(place bottle desk robot_arm)", 0.12),))
    page = panel_html(frame, ["bottle", "bowl", "desk"], "a simulated person drives")
    for text in ("t = 1.50 s", "(pour bottle bowl water robot_arm)", "phase 2 pour", "0.90",
                 "(place bottle desk robot_arm) — 0.12 m", "bottle", "desk", "25 % full",
                 "a simulated person drives", "width:90.0%"):
        assert text in page, text
    assert "<x>" not in page and "&lt;x&gt;" in page  # names are escaped


def test_the_panel_shows_the_goal_posterior_and_a_log_line_carries_it() -> None:
    line = {"t": 2.0, "q": [0.0] * 7, "commanded": {"position": [0, 0, 0], "quaternion": [0, 0, 0, 1]},
            "executed": {"position": [0, 0, 0], "quaternion": [0, 0, 0, 1]},
            "goals": [{"goal": "(filled bowl water)", "p": 0.75},
                      {"goal": "(bound bowl robot_arm)", "p": 0.25}]}
    frame = ViewFrame.from_log(line)
    assert frame.goals == (("(filled bowl water)", 0.75), ("(bound bowl robot_arm)", 0.25))
    page = panel_html(frame, ["bowl"])
    assert "goal posterior" in page and "(filled bowl water)" in page and "width:75.0%" in page
    del line["goals"]  # a log written before goals were reported
    assert "goal posterior" not in panel_html(ViewFrame.from_log(line), ["bowl"])


def test_a_bad_log_is_one_clear_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0.0, "command": [0, 0, 0, 0, 0, 0]}\n', encoding="utf-8")
    with pytest.raises(UserError, match=r"line 1: KeyError"):
        load_frames(bad)
    assert care_kb(["replay", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.jsonl, line 1" in err and "--log" in err


def test_replay_summarises_a_log(pour_run, capsys) -> None:
    assert care_kb(["replay", str(pour_run[0]), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["activities"][0] == "(pick bottle desk robot_arm)"
    assert info["end"] == pytest.approx(9.0, abs=0.011)


def test_a_cue_renders_to_a_wav_of_its_tones(tmp_path: Path) -> None:
    path = tmp_path / "phase.wav"
    write_wav("phase", path)
    with wave.open(str(path)) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, SAMPLE_RATE)
        data = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16)
    assert len(data) == round(0.07 * SAMPLE_RATE)  # one 70 ms tone
    spectrum = np.abs(np.fft.rfft(data))
    peak = np.fft.rfftfreq(len(data), 1.0 / SAMPLE_RATE)[int(np.argmax(spectrum))]
    assert peak == pytest.approx(990.0, abs=SAMPLE_RATE / len(data))  # the FFT bin width
    assert data[0] == 0 and abs(int(data[-1])) < 500  # faded in and out: no click
    assert len(samples("complete")) == round(0.08 * SAMPLE_RATE) * 2 + round(0.14 * SAMPLE_RATE)
    with pytest.raises(KeyError, match="engage"):
        samples("fanfare")


def test_cues_on_engage_phase_change_and_completion() -> None:
    played: list[str] = []
    watch = CueWatcher(played.append)
    steps = [(None, 0, []), ("pick", 1, []), ("pick", 1, []), ("pick", 2, []),
             (None, 0, [{"kind": "activity_done"}]), (None, 0, []), ("pour", 1, [])]
    for activity, phase, events in steps:
        played += watch.cues(activity, phase, events)
    assert played == ["engage", "phase", "complete", "engage"]
    assert set(CUES) == {"engage", "phase", "complete"}


def test_without_an_audio_device_the_speaker_is_silent_and_says_so_once() -> None:
    notes: list[str] = []
    speaker = Speaker(None, note="no audio device: --sound stays silent", warn=notes.append)
    speaker.play("engage")
    speaker.play("complete")
    speaker.close()
    assert notes == ["no audio device: --sound stays silent"]
    assert speaker.played == ["engage", "complete"]


def test_a_speaker_plays_its_cues_in_order_beside_the_loop() -> None:
    heard: list[str] = []
    speaker = Speaker(heard.append)
    for cue in ("engage", "phase", "complete"):
        speaker.play(cue)
    speaker.close()
    assert heard == ["engage", "phase", "complete"]
