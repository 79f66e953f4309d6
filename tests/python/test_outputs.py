"""Outputs checked before a bake and replaced all at once after it, and the
memory check (pure Python, no Blender)."""
import os

import pytest

from pvacc.core import memory, outputs


def snapshot(folder):
    return {name: open(os.path.join(folder, name), "rb").read() for name in sorted(os.listdir(folder))}


def test_staged_files_replace_all_targets_only_on_commit(tmp_path):
    for name in ("a.json", "b.png"):
        (tmp_path / name).write_bytes(b"old " + name.encode())
    before = snapshot(tmp_path)
    with outputs.StagedFiles() as staged:
        for name in ("a.json", "b.png"):
            with open(staged.path_for(tmp_path / name), "wb") as f:
                f.write(b"new " + name.encode())
        # written but not yet in place: the old files are still there, untouched
        assert {k: v for k, v in snapshot(tmp_path).items() if not k.startswith(".pvacc-")} == before
        staged.commit()
    assert snapshot(tmp_path) == {"a.json": b"new a.json", "b.png": b"new b.png"}
    assert oct(os.stat(tmp_path / "a.json").st_mode & 0o777) != oct(0o600)   # not mkstemp's private mode


def test_a_failure_while_writing_leaves_the_old_outputs_and_no_temporary_file(tmp_path):
    (tmp_path / "a.json").write_bytes(b"old")
    (tmp_path / "b.png").write_bytes(b"old png")
    before = snapshot(tmp_path)
    with pytest.raises(OSError, match="disk full"):
        with outputs.StagedFiles() as staged:
            with open(staged.path_for(tmp_path / "a.json"), "wb") as f:
                f.write(b"new")
            staged.path_for(tmp_path / "b.png")
            raise OSError(28, "disk full")
    assert snapshot(tmp_path) == before


def test_prepare_folder_and_file_refuse_what_cannot_be_written(tmp_path):
    afile = tmp_path / "report.json"
    afile.write_text("{}")
    with pytest.raises(outputs.OutputError, match=r"--images .*report\.json: is a file, not a folder"):
        outputs.prepare_folder(afile, "--images")
    with pytest.raises(outputs.OutputError, match=r"--json .*: is a folder, not a file"):
        outputs.prepare_file(tmp_path, "--json")
    with pytest.raises(outputs.OutputError, match=r"--json .*report\.json is a file, not a folder"):
        outputs.prepare_file(afile / "x.json", "--json")
    with pytest.raises(outputs.OutputError, match=r"--images /proc/pvacc-out/x: cannot create the folder"):
        outputs.prepare_folder("/proc/pvacc-out/x", "--images")
    # the good cases create the folders and leave no probe behind
    folder = outputs.prepare_folder(tmp_path / "new" / "images")
    target = outputs.prepare_file(tmp_path / "deep" / "r.json")
    assert os.listdir(folder) == [] and os.listdir(os.path.dirname(target)) == []
    assert afile.read_text() == "{}"


def test_memory_estimate_and_the_texel_size_that_fits():
    need = memory.estimate(1_000_000, 1_048_576)
    assert need == 1_000_000 * memory.BYTES_PER_POINT + 1_048_576 * memory.BYTES_PER_IMAGE_TEXEL
    budget = need / 7.0
    t = memory.fitting_texel_size(0.01, need, budget)
    # points and image texels both scale with 1 / texel^2: at t the estimate fits
    scale = (0.01 / t) ** 2
    assert memory.estimate(1_000_000 * scale, 1_048_576 * scale) <= budget
    assert memory.estimate(1_000_000 * scale, 1_048_576 * scale) > 0.95 * budget
    avail = memory.available_bytes()
    assert avail is None or avail > 0
