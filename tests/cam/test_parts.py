"""Reading parts.json: text that ends up in G-code comments must stay one line."""

import pytest

from cam.parts import parts_from_data
from sfs_base.errors import InputError
from tests.cam.conftest import part_record


@pytest.mark.parametrize("field,value", [
    ("id", "P1\nM3 S1000"),
    ("id", "P1\rG1 X150 Y150 F100"),
    ("id", "P1\x0cM3"),
    ("label", "P2\nM3 S1000"),
    ("id", "Pé"),
])
def test_ids_and_labels_with_control_characters_are_refused(field, value):
    rec = part_record(0)
    if field == "id":
        rec["id"] = value
    else:
        rec["labels"][0]["text"] = value
    with pytest.raises(InputError, match="not printable ASCII") as exc:
        parts_from_data({"parts": [rec]}, "bad.json")
    assert "bad.json" in str(exc.value)


def test_plain_ids_and_labels_pass():
    rec = part_record(0)
    rec["id"], rec["labels"][0]["text"] = "P1-3 (left)", "P1-3 > P2-1"
    (part,) = parts_from_data({"parts": [rec]})
    assert part.id == "P1-3 (left)" and part.labels[0].text == "P1-3 > P2-1"
