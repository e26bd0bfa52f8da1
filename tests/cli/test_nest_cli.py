"""``sfs-cam nest`` and ``sfs-cam profiles``: the job on disk, overrides, and clean failures."""

import json

from sfs_cam.cli import main
from tests.cam.test_part_in_part import frame, small


def _parts_file(tmp_path, records):
    path = tmp_path / "parts.json"
    path.write_text(json.dumps({"parts": records}))
    return path


def test_nest_with_part_in_part_tabs_and_lead_ins(tmp_path, capsys):
    src = _parts_file(tmp_path, [frame(0), frame(1)] + [small(i) for i in range(6)])
    out = tmp_path / "job"
    rc = main(["nest", str(src), "--sheet", "1200x600", "--time", "1", "--lead-in", "1", "--tabs", "2",
               "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "part-in-part:" in text and "8 parts on 1 sheet " in text
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["part_in_part"]) >= 4 and {r["inside"] for r in summary["part_in_part"]} <= {"F0", "F1"}
    for ext in ("gcode", "json", "dxf", "svg", "png"):
        assert (out / f"sheet-01.{ext}").stat().st_size > 0
    gcode = (out / "sheet-01.gcode").read_text()
    off = main(["nest", str(src), "--sheet", "1200x600", "--time", "1", "--no-part-in-part", "-o", str(tmp_path / "b")])
    assert off == 0 and not json.loads((tmp_path / "b" / "summary.json").read_text())["part_in_part"]
    assert gcode.count("G0") > 0


def test_bad_override_and_oversized_part_write_nothing(tmp_path, capsys):
    src = _parts_file(tmp_path, [small(0)])
    out = tmp_path / "job"
    assert main(["nest", str(src), "--tabs", "2", "--tab-width", "0.01", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "--tab-width 0.01 must be wider than the 0.05 mm kerf of stainless-0.5" in err
    assert not out.exists()
    big = _parts_file(tmp_path, [frame(0, w=3000.0)])
    assert main(["nest", str(big), "--time", "1", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "part F0" in err and "does not fit" in err and not out.exists()


def test_profiles_commands(tmp_path, capsys):
    assert main(["profiles", "list"]) == 0
    assert "stainless-0.5" in capsys.readouterr().out
    assert main(["profiles", "show", "stainless-0.5"]) == 0
    shown = capsys.readouterr().out
    assert "part_in_part" in shown or "sheet" in shown
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "material"\nname = "x"\n')
    assert main(["profiles", "check", str(bad)]) == 1
    assert str(bad) in capsys.readouterr().err


def test_profiles_list_marks_a_profile_that_would_be_refused(tmp_path, capsys, monkeypatch):
    """A user's profile that parses but would not load is listed as INVALID with the reason,
    the bundled ones as ok (issue 32: an invalid profile was listed like a valid one)."""
    (tmp_path / "bad.toml").write_text('kind = "material"\nname = "bad"\n')
    monkeypatch.setenv("SFS_CAM_PROFILES", str(tmp_path))
    assert main(["profiles", "list"]) == 0
    rows = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines()}
    assert rows["profile"].split()[:3] == ["profile", "kind", "status"]
    assert rows["bad"].split()[1:3] == ["material", "INVALID"] and "missing key" in rows["bad"]
    assert rows["stainless-0.5"].split()[1:3] == ["material", "ok"]


def test_reproducible_runs_repeat_exactly(tmp_path):
    src = _parts_file(tmp_path, [small(i) for i in range(5)])
    outs = []
    for k in range(2):
        out = tmp_path / f"job{k}"
        assert main(["nest", str(src), "--time", "1", "--seed", "4", "--reproducible", "--sheet", "500x300",
                     "--profile", "cardstock-0.3", "-o", str(out)]) == 0
        outs.append({p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".gcode", ".dxf", ".svg", ".json")})
    assert outs[0] == outs[1] and any(n.endswith(".dxf") for n in outs[0])  # the DXF too, byte for byte


def test_sheet_files_a_laser_shop_can_import(tmp_path):
    """One palette in DXF and SVG, the stock outline on a layer that is off and never cut,
    real extents, and the kerf note in both files."""
    import xml.etree.ElementTree as ET

    import ezdxf

    from cam.sheet_files import KERF_NOTE, SHEET_LAYERS

    src = _parts_file(tmp_path, [small(i) for i in range(3)])
    out = tmp_path / "job"
    assert main(["nest", str(src), "--time", "1", "--reproducible", "--sheet", "500x300", "--profile", "cardstock-0.3",
                 "-o", str(out)]) == 0
    doc = ezdxf.readfile(out / "sheet-01.dxf")
    assert doc.header["$EXTMIN"][:2] == (0.0, 0.0) and doc.header["$EXTMAX"][:2] == (500.0, 300.0)
    sheet = doc.layers.get("SHEET")
    assert sheet.is_off() and not sheet.dxf.plot
    assert all(e.dxf.layer != "0" for e in doc.modelspace())
    assert KERF_NOTE in str(dict(doc.header.custom_vars))
    svg = ET.parse(out / "sheet-01.svg").getroot()
    ns = "{http://www.w3.org/2000/svg}"
    for g in svg.iter(ns + "g"):
        if g.get("id") in SHEET_LAYERS:
            colour = doc.layers.get(g.get("id")).rgb
            assert g.get("stroke") == "#{:02x}{:02x}{:02x}".format(*colour)  # the same colour in both
        elif g.get("id") == "SHEET":
            assert "display:none" in g.get("style")
    assert KERF_NOTE in (svg.find(ns + "desc").text or "")


def test_rotations_as_a_list_of_angles(tmp_path):
    """Grained stainless may be flipped but not turned: --rotations 0,180."""
    import json

    src = _parts_file(tmp_path, [small(i) for i in range(6)])
    out = tmp_path / "job"
    assert main(["nest", str(src), "--time", "1", "--reproducible", "--rotations", "0,180", "--sheet", "500x300",
                 "--profile", "cardstock-0.3", "-o", str(out)]) == 0
    angles = {round(p["rotation"]) % 360 for s in out.glob("sheet-*.json") for p in json.loads(s.read_text())["parts"]}
    assert angles <= {0, 180}
    assert main(["nest", str(src), "--rotations", "sideways", "-o", str(tmp_path / "bad")]) == 1
