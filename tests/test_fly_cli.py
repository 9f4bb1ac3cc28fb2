"""``zsp fly``'s command line: its bad input is one line and exit 2, before anything is planned or sent."""

from __future__ import annotations

import json
import socket
from datetime import datetime, timedelta, timezone

import pytest

from _watched import scenario_document
from zsp.cli import main


@pytest.mark.parametrize("monitor, message", [
    ({"response": "fly"}, "monitor.response: expected one of ['alert', 'hold', 'return', 'land'], got 'fly'"),
    ({"rate_hz": 100}, "monitor.rate_hz: must be within [0.2, 50] Hz, got 100.0"),
    ({"rate": 5}, "monitor.rate: unknown field; allowed are ['rate_hz', 'response']"),
])
def test_a_bad_monitor_section_is_one_line(tmp_path, capsys, monitor, message):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps({**scenario_document(), "monitor": monitor}))
    assert main(["fly", str(path), "--link", "a=udpout:127.0.0.1:9", "--link", "b=udpout:127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"zsp fly: error: {path}: {message}"]


def test_until_must_be_positive(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", "simulation-2", "--until", "-5"])
    assert exit_.value.code == 2 and "argument --until" in capsys.readouterr().err


def test_web_must_be_a_port(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fly", "simulation-2", "--web", "70000"])
    assert exit_.value.code == 2 and "argument --web: expected a port in 0..65535, got '70000'" in capsys.readouterr().err


def test_a_taken_web_port_is_one_line_before_anything_is_sent(tmp_path, capsys):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(scenario_document()))
    start = (datetime.now(timezone.utc) + timedelta(hours=1)).strftime("%Y-%m-%dT%H:%M:%SZ")
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert main(["fly", str(path), "--deconflict", "--start", start, "--link", "a=udpout:127.0.0.1:9", "--link",
                     "b=udpout:127.0.0.1:9", "--web", str(port), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith(f"zsp fly: error: --web {port}: cannot listen on 127.0.0.1:{port}: "), err
    assert not list(tmp_path.glob("*.tlog"))                      # nothing was opened, let alone sent
