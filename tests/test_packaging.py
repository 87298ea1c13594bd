"""The engine's wheel inside the extension zip (ssdo_addon/commands/packaging.py)."""

import shutil
import zipfile

from ssdo_addon.commands.packaging import ENGINE_DIR, write_engine_wheel


def test_the_engine_wheel_is_the_same_bytes_for_the_same_source_and_a_new_version_for_a_new_one(tmp_path):
    """Blender installs a wheel whose name and version it has already as it was: a rebuilt engine
    must carry a version of its own, or a reinstalled extension would run the old engine."""
    engine = tmp_path / "src" / "ssdo_addon"
    shutil.copytree(ENGINE_DIR, engine, ignore=shutil.ignore_patterns("__pycache__"))
    first, again, changed = tmp_path / "first", tmp_path / "again", tmp_path / "changed"
    for folder in (first, again, changed):
        folder.mkdir()
    one = write_engine_wheel(first, "0.1.0", engine)
    assert write_engine_wheel(again, "0.1.0", engine).read_bytes() == one.read_bytes()
    (engine / "errors.py").write_text((engine / "errors.py").read_text() + "\n# changed\n")
    other = write_engine_wheel(changed, "0.1.0", engine)
    assert one.name.startswith("ssdo_addon-0.1.0+") and other.name.startswith("ssdo_addon-0.1.0+")
    assert other.name != one.name
    with zipfile.ZipFile(one) as wheel:
        names = wheel.namelist()
    assert "ssdo_addon/__init__.py" in names and "ssdo_addon/estimators/bitmask.py" in names
    dist_info = one.name.split("-py3")[0] + ".dist-info"
    assert {f"{dist_info}/METADATA", f"{dist_info}/WHEEL", f"{dist_info}/RECORD"} <= set(names)
