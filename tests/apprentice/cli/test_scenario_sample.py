"""`apprentice scenario sample`: a family of real netconvert roads, each a checkable scenario folder,
built once through the road cache; bad input is one line and exit code 2, with nothing written."""

from __future__ import annotations

import json
import shutil

import pytest

from apprentice.cli.main import main
from sumo_net.family import FamilySpec
from sumo_net.family_folder import MANIFEST, SPEC_COPY
from sumo_net.road_cache import layout_key
from tests.helpers import BAD_SPECS, apprentice_here


def _cache_state(cache):
    """Each cache entry's files and their modification times (ns)."""
    files = [p for p in cache.rglob("*") if p.is_file() and p.name != ".lock"]
    return {p.relative_to(cache): p.stat().st_mtime_ns for p in files}


def test_a_family_is_built_checked_and_reused_from_the_cache(tmp_path, small_family, capsys):
    out, cache = tmp_path / "family", tmp_path / "cache"
    flags = ["--n", "3", "--seed", "2", "--out", out, "--cache", cache]
    result = apprentice_here("scenario", "sample", small_family, *flags)
    assert result.returncode == 0, result.stderr
    manifest = json.loads((out / MANIFEST).read_text())
    assert (out / SPEC_COPY).read_text() == small_family.read_text()
    assert [r["folder"] for r in manifest["roads"]] == ["road-000", "road-001", "road-002"]
    assert (manifest["n"], manifest["seed"], len(manifest["spec_sha256"])) == (3, 2, 64)
    for road in manifest["roads"]:
        assert main(["scenario", "check", str(out / road["folder"]), "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["stop_line_m"] == pytest.approx(road["approach_m"], abs=0.01)
        assert summary["stop_junction_type"] == road["stop_type"]
        assert [s["kmh"] for s in summary["limits"]] == [kmh for _, kmh in road["limits"]]
        assert summary["vehicle"]["mass"] == road["vehicle"]["mass"]
    built = _cache_state(cache)
    layouts = [road.layout for road in FamilySpec.load(small_family).sample(3, seed=2)]
    keys = [r["cache_key"] for r in manifest["roads"]]
    assert keys == [layout_key(layout) for layout in layouts]
    assert {p.parts[0] for p in built} == set(keys)

    shutil.rmtree(out / "road-001")  # replaced whole by the next call
    assert main(["scenario", "sample", str(small_family), *map(str, flags), "--force"]) == 0
    assert _cache_state(cache) == built  # nothing built, nothing touched
    assert json.loads((out / MANIFEST).read_text()) == manifest
    assert (out / "road-001" / "road.net.xml").is_file()

    edges = out / "road-000" / "road.edg.xml"  # a copy: editing it leaves the cache alone
    edges.write_text(edges.read_text().replace('speed="', 'speed="0', 1))  # same limit, other text
    assert main(["scenario", "build", "--from", str(out / "road-000")]) == 0
    assert _cache_state(cache) == built


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_a_bad_family_file_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    text, expected = BAD_SPECS[case]
    spec, out, cache = tmp_path / "bad.toml", tmp_path / "out", tmp_path / "cache"
    spec.write_text(text)
    argv = ["scenario", "sample", str(spec), "--n", "2", "--out", str(out), "--cache", str(cache)]
    assert main(argv) == 2
    err = _one_line(capsys)
    assert str(spec) in err and expected in err
    assert not out.exists() and not cache.exists()


def test_bad_flags_and_destinations_are_one_line_exit_2(tmp_path, capsys, small_family):
    cache = tmp_path / "cache"
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    cases = [
        (["--n", "0", "--out", str(tmp_path / "a")], "--n"),
        (["--n", "2", "--seed", "-1", "--out", str(tmp_path / "b")], "seed"),
        (["--n", "2", "--workers", "0", "--out", str(tmp_path / "c")], "--workers"),
        (["--n", "2", "--out", str(theirs), "--force"], "not made by scenario sample"),
    ]
    for flags, expected in cases:
        assert main(["scenario", "sample", str(small_family), *flags, "--cache", str(cache)]) == 2
        assert expected in _one_line(capsys)
    assert not any((tmp_path / name).exists() for name in "abc")
    assert [p.name for p in theirs.iterdir()] == ["notes.txt"] and not cache.exists()
