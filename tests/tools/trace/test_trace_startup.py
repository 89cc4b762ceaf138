"""Start-up of `ladder trace decode|report`: no python-can for a candump log, no cantools with the DBC cached."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from can_io.codec import load_codec
from can_io.dbc import DEFAULT_DBC
from can_io.errors import DbcError
from tools.trace import dbc
from tools.trace.dbc import TraceCodec, as_trace_codec, load_trace_codec, parse_trace_codec
from tools.trace.synth import synthetic_frames, write_candump

REPO = Path(__file__).resolve().parents[3]
HEAVY = ("can", "cantools", "pyarrow.compute", "pandas", "tqdm")

#: runs `ladder ARGV...`, then prints which of HEAVY it imported, as JSON
RUN_AND_LIST = """
import json, sys
from tools import cli
code = cli.main(sys.argv[2:])
print(json.dumps({"code": code, "imported": [name for name in json.loads(sys.argv[1]) if name in sys.modules]}))
"""


def run_ladder(cache: Path, *argv: str) -> tuple[int, set[str]]:
    """Exit code of `ladder ARGV...` in a fresh interpreter whose user cache folder is ``cache``, and the
    modules of :data:`HEAVY` it imported."""
    environment = {**os.environ, "PYTHONPATH": str(REPO), "XDG_CACHE_HOME": str(cache)}
    done = subprocess.run([sys.executable, "-c", RUN_AND_LIST, json.dumps(HEAVY), *argv], capture_output=True,
                          text=True, cwd=REPO, env=environment, timeout=120, check=True)
    outcome = json.loads(done.stdout.splitlines()[-1])
    return outcome["code"], set(outcome["imported"])


@pytest.fixture
def small_log(tmp_path: Path) -> Path:
    return write_candump(tmp_path / "small.log", list(synthetic_frames(load_codec(), 300, seed=5)))


def test_a_decode_of_a_candump_log_with_the_dbc_cached_imports_neither_python_can_nor_cantools(
        tmp_path: Path, small_log: Path) -> None:
    cache = tmp_path / "cache"
    argv = ("trace", "decode", str(small_log), "--to", str(tmp_path / "out.parquet"), "--quiet")
    code, first = run_ladder(cache, *argv)
    assert code == 0 and "cantools" in first  # the DBC parsed once ...
    assert list((cache / "ladder-ecu" / dbc.CACHE_FOLDER).glob("*.json"))  # ... and kept
    code, cached = run_ladder(cache, *argv)
    assert code == 0 and not cached, f"imported {sorted(cached)}"


def test_a_report_with_the_dbc_cached_imports_no_cantools(tmp_path: Path, small_log: Path) -> None:
    cache = tmp_path / "cache"
    for _ in range(2):
        code, imported = run_ladder(cache, "trace", "report", str(small_log), "--quiet", "--no-control")
        assert code == 0
    assert "cantools" not in imported


def test_the_cached_codec_is_the_parsed_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    parsed = parse_trace_codec()
    stored = load_trace_codec()  # parsed and stored
    cached = load_trace_codec()  # read back
    assert json.dumps(cached.to_json()) == json.dumps(stored.to_json()) == json.dumps(parsed.to_json())
    assert json.dumps(as_trace_codec(load_codec()).to_json()) == json.dumps(parsed.to_json())
    assert any(message.e2e is not None for message in cached)


def test_the_cache_is_keyed_by_content_and_code(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    copy = tmp_path / "bus.dbc"
    copy.write_bytes(DEFAULT_DBC.read_bytes())
    before = load_trace_codec(copy)
    copy.write_text(DEFAULT_DBC.read_text().replace("BO_ 256 TipGyro", "BO_ 256 Joystick"))
    assert "Joystick" in {message.name for message in load_trace_codec(copy)}  # new content, parsed again
    monkeypatch.setattr(dbc, "parse_trace_codec", lambda path: TraceCodec((), {}, 1))
    assert [m.name for m in load_trace_codec(copy)] == [m.name for m in load_trace_codec(copy)]  # from the cache
    monkeypatch.setattr(dbc, "CACHE_SOURCES", (*dbc.CACHE_SOURCES, copy))  # other code reading the DBC
    assert list(load_trace_codec(copy)) == []  # parsed again (by the stand-in)
    assert before.messages


def test_an_unwritable_or_damaged_cache_is_ignored(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))  # the cache folder cannot be created
    assert load_trace_codec().messages
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    load_trace_codec()
    (stored,) = (tmp_path / "cache").rglob("*.json")
    stored.write_text('{"format": 1, "project"')  # cut off
    assert json.dumps(load_trace_codec().to_json()) == json.dumps(parse_trace_codec().to_json())
    assert json.loads(stored.read_text())["codec"]  # written again whole


def test_a_bad_dbc_is_refused_and_not_cached(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    broken = tmp_path / "broken.dbc"
    broken.write_text("BO_ this is not a DBC\n")
    with pytest.raises(DbcError, match="cannot load DBC file"):
        load_trace_codec(broken)
    assert not list(tmp_path.glob("cache/**/*.json"))
