"""Vector sets (tools/vectors/vector_set.py) and the committed reference set
firmware_ref/vectors/controller: gzip data files whose manifest hashes their text, an index
that pins every case, ``regenerate`` rewriting the outputs from the recorded inputs without
numpy, and ``generate --set`` reporting for review what each rewritten case changed."""
from __future__ import annotations

import contextlib
import gzip
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import tools.cli
from tools.vectors.engine import change
from tools.vectors.format import read_case
from tools.vectors.targets import TARGETS
from tools.vectors.vector_set import INDEX_NAME

ROOT = Path(__file__).resolve().parents[3]
COMMITTED = TARGETS["controller"].committed_set
#: imports numpy or scipy fail in this interpreter: then runs ``ladder ARGS``
WITHOUT_NUMPY = """
import sys
class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in ("numpy", "scipy"):
            raise ImportError(f"{name} refused: the outputs must not need it")
sys.meta_path.insert(0, Refuse())
import tools.cli
sys.exit(tools.cli.main(sys.argv[1:]))
"""


def ladder(*args: object) -> tuple[int, str, str]:
    """``ladder vectors ARGS`` in process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = tools.cli.main(["vectors", *map(str, args), "--quiet"])
    assert "Traceback" not in err.getvalue()
    return code, out.getvalue(), err.getvalue()


def files(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


@pytest.fixture
def iir_set(tmp_path: Path) -> Path:
    """The example target's cases written as a set."""
    out = tmp_path / "iir"
    code, text, err = ladder("generate", "--target", "iir_lowpass", "--implementation", "python", "--out", out, "--set")
    assert code == 0, err
    assert text.count(": new") == len(TARGETS["iir_lowpass"].cases(1)) and f"wrote {out / INDEX_NAME}" in text
    return out


def test_a_set_holds_gzip_data_files_hashed_by_their_text(iir_set: Path) -> None:
    for case in sorted(path for path in iir_set.iterdir() if path.is_dir()):
        manifest = json.loads((case / "manifest.json").read_text())
        for group in ("inputs", "outputs"):
            data = (case / manifest[group]["file"]).read_bytes()
            assert manifest[group]["file"] == f"{group}.hex.gz"
            assert data[4:8] == b"\0\0\0\0"  # gzip MTIME 0: the bytes do not depend on the day
            text = gzip.decompress(data)
            assert text.startswith(b"# ") and manifest[group]["sha256"] == hashlib.sha256(text).hexdigest()
    index = json.loads((iir_set / INDEX_NAME).read_text())
    assert [entry["case"] for entry in index["cases"]] == sorted(path.name for path in iir_set.iterdir() if path.is_dir())


def test_a_plain_and_a_compressed_copy_hold_the_same_rows(iir_set: Path, iir_vectors: list[Path]) -> None:
    for plain in iir_vectors:
        compressed = read_case(iir_set / plain.name)
        assert compressed.compressed and not read_case(plain).compressed
        assert (compressed.case, compressed.outputs) == (read_case(plain).case, read_case(plain).outputs)


def test_rewriting_an_unchanged_set_keeps_every_byte_and_says_so(iir_set: Path) -> None:
    before = files(iir_set)
    code, text, err = ladder("regenerate", iir_set)
    assert code == 0, err
    lines = [line for line in text.splitlines() if line.endswith("cycles): unchanged")]
    assert len(lines) == len(TARGETS["iir_lowpass"].cases(1))
    assert files(iir_set) == before


@pytest.mark.parametrize("damage, message", [
    (lambda s: shutil.rmtree(s / "step_1hz"), r"case 'step_1hz' is listed but .* is missing"),
    (lambda s: shutil.copytree(s / "step_1hz", s / "step_copy"), r"case folders \['step_copy'\] are not in the index"),
    (lambda s: (s / "step_1hz" / "manifest.json").write_text(
        (s / "step_1hz" / "manifest.json").read_text().replace('"seed": "1"', '"seed": "2"')),
     r"manifest.json: SHA-256 differs from the index's"),
    (lambda s: (s / INDEX_NAME).write_text("{"), r"index.json: line 1: not valid JSON"),
    (lambda s: (s / "step_1hz" / "outputs.hex.gz").write_bytes(
        (s / "step_1hz" / "outputs.hex.gz").read_bytes()[:-20]), r"outputs.hex.gz: not a complete gzip stream"),
], ids=["case removed", "case added", "manifest edited", "index broken", "gzip truncated"])
def test_verify_refuses_a_damaged_set_naming_what_changed(iir_set: Path, damage, message: str) -> None:
    assert ladder("verify", iir_set, "--implementation", "python")[0] == 0
    damage(iir_set)
    code, text, err = ladder("verify", iir_set, "--implementation", "python")
    assert code == 2 and not text
    assert re.search(message, err), err
    assert "restore" in err or "regenerate" in err


def test_change_names_the_first_divergence_of_inputs_and_outputs(iir_vectors: list[Path]) -> None:
    before = read_case(iir_vectors[0])
    assert change(None, before) == "new" and change(before, before) == "unchanged"
    rows = [list(row) for row in before.outputs]
    rows[3][0] += 1
    after = type(before)(before.path, before.spec, before.case, tuple(map(tuple, rows)), before.provenance)
    column = before.spec.outputs[0]
    assert change(before, after) == (f"outputs differ from cycle 3 ({column.name} {column.to_hex(before.outputs[3][0])}"
                                     f" -> {column.to_hex(rows[3][0])}), 1 cycles differ")


def test_regenerate_refuses_cases_whose_inputs_the_target_no_longer_reads(iir_set: Path) -> None:
    manifest_path = iir_set / "step_1hz" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["inputs"]["columns"][0]["description"] = "another input"
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    code, _, err = ladder("regenerate", iir_set / "step_1hz")
    assert code == 2 and "its inputs cannot be replayed: record the case again with 'ladder vectors generate" in err


def test_the_committed_set_is_pinned_by_its_index_and_matches_the_documented_cases() -> None:
    index = json.loads((COMMITTED / INDEX_NAME).read_text())
    documented = re.findall(r"^\| `([\w.-]+)` \|", (ROOT / "docs" / "c_twin.md").read_text(encoding="utf-8"), re.M)
    assert [entry["case"] for entry in index["cases"]] == sorted(documented)
    assert {entry["generator"] for entry in index["cases"]} == {"controller"}
    cycles = [entry["cycles"] for entry in index["cases"]]
    assert max(cycles) <= 3000 and sum(cycles) <= 24_000


def test_the_committed_outputs_are_the_reference_s_without_numpy(tmp_path: Path) -> None:
    """The outputs follow from the committed inputs by integers alone: regenerating them in an
    interpreter that cannot import numpy or scipy rewrites no byte."""
    copy = Path(shutil.copytree(COMMITTED, tmp_path / "controller"))
    result = subprocess.run([sys.executable, "-c", WITHOUT_NUMPY, "vectors", "regenerate", str(copy), "--quiet"],
                            capture_output=True, text=True, cwd=ROOT, check=False,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("cycles): unchanged") == len(json.loads((COMMITTED / INDEX_NAME).read_text())["cases"])
    assert files(copy) == files(COMMITTED)


@pytest.mark.slow
def test_recording_the_cases_again_reproduces_the_committed_set(tmp_path: Path) -> None:
    """The stimuli come from closed-loop runs of the plant (numpy): on this machine's numpy
    the recording gives the committed bytes. If it fails elsewhere with only numpy or BLAS
    different, the committed set stays the reference (docs/vectors.md); if cases.py
    changed, record the changed cases with ``ladder vectors generate --set`` and review."""
    out = Path(shutil.copytree(COMMITTED, tmp_path / "controller"))
    code, text, err = ladder("generate", "--target", "controller", "--implementation", "python", "--out", out)
    assert code == 0, err
    changed = [line for line in text.splitlines() if line.startswith("wrote") and "cycles): unchanged" not in line
               and not line.endswith(INDEX_NAME)]
    assert not changed, "\n".join(changed)
    assert files(out) == files(COMMITTED)


def test_a_case_generated_into_a_set_joins_its_index_and_a_dropped_case_leaves_it(tmp_path: Path) -> None:
    out = tmp_path / "iir"
    names = [case.name for case in TARGETS["iir_lowpass"].cases(1)]
    assert ladder("generate", "--target", "iir_lowpass", "--implementation", "python", "--out", out,
                  "--set", "--case", names[0])[0] == 0
    code, text, err = ladder("generate", "--target", "iir_lowpass", "--implementation", "python", "--out", out,
                             "--case", names[1])  # the folder is a set: it stays one
    assert code == 0, err
    assert f"wrote {out / names[1]} (" in text and text.rstrip().endswith(f"wrote {out / INDEX_NAME}")
    assert read_case(out / names[1]).compressed
    assert [entry["case"] for entry in json.loads((out / INDEX_NAME).read_text())["cases"]] == sorted(names[:2])
    shutil.copytree(out / names[0], out / "retired")  # a case the target no longer has
    (out / "retired" / "manifest.json").write_text((out / "retired" / "manifest.json").read_text().replace(
        f'"case": "{names[0]}"', '"case": "retired"'))
    code, text, err = ladder("generate", "--target", "iir_lowpass", "--implementation", "python", "--out", out)
    assert code == 0, err
    assert f"removed {out / 'retired'} (no longer a case of target 'iir_lowpass')" in text
    assert not (out / "retired").exists()
    assert ladder("verify", out, "--implementation", "python")[0] == 0
