"""Profiles: shipped ones load; bad files give file, key and allowed range."""

import pytest

from profiles import ProfileError, list_profiles, load_machine, load_material, load_profile


def test_shipped_profiles_load():
    names = {n for n, _, _ in list_profiles()}
    assert {"stainless-0.5", "cardstock-0.3", "grbl-1.1-laser", "grblhal-fibre"} <= names
    m = load_material("stainless-0.5")
    assert m.thickness == 0.5 and m.valley.period == 1.5 and m.hole_diameter == pytest.approx(3.4)
    assert load_machine(m.machine).dialect == "grblhal"
    assert load_machine("grbl-1.1-laser").rx_buffer == 128


def _write(tmp_path, text, name="p.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = (open(__import__("profiles").SHIPPED / "stainless-0.5.toml").read())


@pytest.mark.parametrize("change,match", [
    (("speed = 1500.0", "speed = -3.0", 1), r"cut.speed' = -3.0 is out of range \[1.0, 200000.0\]"),
    (("kerf = 0.05", "kerf = 0.05\nlaser_colour = 3", 1), "unknown key 'laser_colour'"),
    (("density = 0.4", "density = 1.4", 1), r"perforation.valley.density' = 1.4 is out of range"),
    (('rotations = "90"', 'rotations = "sideways"', 1), "expected fixed, 90, free or a list of angles"),
    (("passes = 1", "passes = 1.5", 1), "must be an integer"),
    (("air = true", "air = 1", 1), "true or false"),
    (("tabs = 0", "tabs = 2", 1), None),  # fine on its own ...
    (("tab_width = 0.5 ", "tab_width = 0.04 ", 1), "'tab_width' = 0.04 is out of range"),
])
def test_bad_profiles(tmp_path, change, match):
    old, new, count = change
    assert old in BASE
    p = _write(tmp_path, BASE.replace(old, new, count))
    if match is None:
        assert load_material(str(p)).tabs == 2
        return
    with pytest.raises(ProfileError, match=match) as exc:
        load_profile(str(p))
    assert str(p) in str(exc.value)


def test_optional_keys_default_and_tabs_wider_than_kerf(tmp_path):
    text = "\n".join(ln for ln in BASE.splitlines() if not ln.startswith(("lead_in", "tabs", "tab_width", "part_in")))
    m = load_material(str(_write(tmp_path, text)))
    assert (m.lead_in, m.tabs, m.sheet.part_in_part) == (0.0, 0, True)
    bad = BASE.replace("tabs = 0 ", "tabs = 3 ").replace("tab_width = 0.5 ", "tab_width = 0.05 ")
    with pytest.raises(ProfileError, match="wider than the kerf"):
        load_material(str(_write(tmp_path, bad, "q.toml")))


def test_missing_key_and_bad_toml(tmp_path):
    with pytest.raises(ProfileError, match="missing key 'thickness'"):
        load_profile(str(_write(tmp_path, BASE.replace("thickness = 0.5\n", ""))))
    with pytest.raises(ProfileError, match="not valid TOML"):
        load_profile(str(_write(tmp_path, "kind = \n")))
    with pytest.raises(ProfileError, match="no profile named"):
        load_profile("nosuch")


def test_user_folder_overrides(tmp_path, monkeypatch):
    monkeypatch.setenv("SFS_CAM_PROFILES", str(tmp_path))
    _write(tmp_path, BASE.replace("kerf = 0.05", "kerf = 0.08"), "stainless-0.5.toml")
    assert load_material("stainless-0.5").kerf == pytest.approx(0.08)
    assert next(p for n, _, p in list_profiles() if n == "stainless-0.5").parent == tmp_path


def test_fastener_table(tmp_path):
    """The shipped profile's M3 table; a profile of before [fastener] (a top-level
    hole_diameter) keeps loading; two holes that disagree, or an unknown key, are refused."""
    m = load_material("stainless-0.5")
    assert (m.fastener.name, m.fastener.hole, m.fastener.washer, m.fastener.spacing) == ("M3", 3.4, 7.0, 40.0)
    assert m.fastener.widest == 7.0
    old = "hole_diameter = 3.0\n" + BASE.split("[fastener]")[0]
    m = load_material(str(_write(tmp_path, old, "old.toml")))
    assert m.fastener.hole == m.hole_diameter == 3.0 and m.fastener.washer == 7.0
    with pytest.raises(ProfileError, match="'hole_diameter' = 3.0 and 'fastener.hole' = 3.4 disagree"):
        load_material(str(_write(tmp_path, "hole_diameter = 3.0\n" + BASE, "both.toml")))
    with pytest.raises(ProfileError, match="unknown key 'fastener.thread'"):
        load_material(str(_write(tmp_path, BASE.replace("spacing = 40.0", "spacing = 40.0\nthread = 0.5"), "k.toml")))


def test_a_machine_in_spindle_mode_is_refused(tmp_path):
    """laser_mode is read: sfs-cam's jobs (M4, G0 with the beam off) are for laser mode only."""
    from profiles import load_profile
    from sfs_base.errors import ProfileError

    text = (__import__("profiles").SHIPPED / "grbl-1.1-laser.toml").read_text()
    assert "laser_mode = true" in text
    ok = _write(tmp_path, text, "ok.toml")
    assert load_profile(str(ok)).laser_mode  # the mutation below is the only change
    p = _write(tmp_path, text.replace("laser_mode = true", "laser_mode = false"), "spindle.toml")
    with pytest.raises(ProfileError, match=r"spindle\.toml: 'laser_mode' = false.*\$32=1"):
        load_profile(str(p))
