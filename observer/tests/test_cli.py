"""The command line without drones: typos get a suggestion, bad numbers and bad output paths are refused up
front as one line with exit code 2, missing output folders are created, and replay writes its pictures."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_observer.cli import main, suggestions, watch_parser

ENV = {**os.environ, "MPLBACKEND": "Agg"}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "swarm_observer", *args], env=ENV, capture_output=True, text=True,
                          timeout=120)


def nowhere() -> str:
    """An endpoint nobody listens on (a port just freed)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def error_of(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    return capsys.readouterr().err


def test_a_mistyped_option_gets_the_nearest_one(capsys: pytest.CaptureFixture[str]) -> None:
    err = error_of(capsys, ["--conect", "tcp/127.0.0.1:7447", "--txt"])
    assert "unknown option --conect: did you mean --connect?" in err, err
    assert "unknown option --txt: did you mean --text?" in err, err
    err = error_of(capsys, ["replay", "r.jsonl", "--out", "m.png", "--frame", "4", "--gfi", "m.gif"])
    assert "unknown option --gfi: did you mean --gif?" in err and "unknown option --frame" not in err, err


def test_a_mistyped_subcommand_gets_replay(capsys: pytest.CaptureFixture[str]) -> None:
    assert "did you mean 'replay'?" in error_of(capsys, ["rplay", "r.jsonl"])


def test_abbreviations_and_values_are_not_typos() -> None:
    options = watch_parser()._option_names()  # type: ignore[attr-defined]
    assert suggestions(["--tex", "--conn", "tcp/1.2.3.4:5", "--timeout=3", "--", "--x"], options) == []


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--connect", "x", "--timeout", "-1"], "--timeout: '-1' is not a number of seconds >= 0"),
        (["--connect", "x", "--connect-timeout", "soon"], "'soon' is not a number of seconds"),
        (["--connect", "x", "--target", "80"], "--target: '80' is not a share in (0, 1]"),
        (["replay", "r.jsonl", "--out", "m.png", "--frames", "1"], "--frames: '1' is not a whole number >= 2"),
    ],
)
def test_numbers_are_checked_up_front(capsys: pytest.CaptureFixture[str], argv: list[str], says: str) -> None:
    assert says in error_of(capsys, argv)


def test_missing_output_folders_are_created_before_joining(tmp_path: Path) -> None:
    record, snap = tmp_path / "new" / "deeper" / "r.jsonl", tmp_path / "pics" / "x.png"
    r = run("--connect", nowhere(), "--text", "--connect-timeout", "1", "--record", str(record), "--snapshot",
            str(snap))
    assert r.returncode == 2 and "could not connect" in r.stderr, r.stderr
    assert record.parent.is_dir() and snap.parent.is_dir()
    assert list(record.parent.iterdir()) == [] and list(snap.parent.iterdir()) == [], "a probe file was left"


@pytest.mark.parametrize("flag", ["--record", "--snapshot"])
def test_an_unwritable_output_is_refused_before_joining(tmp_path: Path, flag: str) -> None:
    blocker = tmp_path / "nodir"
    blocker.write_text("a file where the folder should be")
    bad = blocker / ("r.jsonl" if flag == "--record" else "x.png")
    # A long connect timeout: the refusal must come before any attempt to join.
    r = run("--connect", nowhere(), "--text", "--connect-timeout", "100", flag, str(bad))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {flag} {bad}: cannot create the folder"), r.stderr


def test_a_snapshot_needs_a_picture_type_and_a_file_name(tmp_path: Path) -> None:
    r = run("--connect", nowhere(), "--text", "--snapshot", str(tmp_path / "x.txt"))
    assert r.returncode == 2 and "give a picture file ending in .png" in r.stderr, r.stderr
    r = run("--connect", nowhere(), "--text", "--snapshot", str(tmp_path))
    assert r.returncode == 2 and "is a folder; give a file name" in r.stderr, r.stderr


def test_replay_creates_its_output_folder(recording: Path, tmp_path: Path) -> None:
    out, gif = tmp_path / "gifs" / "m.png", tmp_path / "gifs" / "m.gif"
    r = run("replay", str(recording), "--out", str(out), "--gif", str(gif), "--frames", "3")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and gif.read_bytes()[:6] == b"GIF89a"
    assert f"wrote {out}" in r.stdout and f"wrote {gif}" in r.stdout
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == [], "a temporary file was left"


def test_replay_refuses_an_unwritable_output_in_one_line(recording: Path, tmp_path: Path) -> None:
    (tmp_path / "gifs").write_text("not a folder")
    r = run("replay", str(recording), "--out", str(tmp_path / "gifs" / "m.png"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "--out" in r.stderr and "gifs" in r.stderr and "Errno" not in r.stderr, r.stderr
