"""Config error formatting: one bad item of a tuple array gives its own line only."""

import pytest

from soilbin.config import ConfigModel, field, validate
from soilbin.errors import InputError


class _Item(ConfigModel):
    width_mm: float = field(..., unit="mm", gt=0.0)


class _Items(ConfigModel):
    item: tuple[_Item, ...] = field(..., min_length=1)
    pair: tuple[_Item, ...] = field((_Item(width_mm=1.0), _Item(width_mm=1.0)), min_length=2)


def test_a_bad_item_of_a_tuple_array_is_not_followed_by_a_length_error():
    # pydantic also reports the tuple "should have at least 1 item after validation, not
    # 0" with the whole array as its value: a second, misleading line
    with pytest.raises(InputError) as info:
        validate(_Items, {"item": [{"width_mm": -1.0}]}, source="c.toml")
    assert str(info.value) == ("c.toml: field 'item.0.width_mm' = -1.0 mm: Input should be "
                               "greater than 0")


def test_a_tuple_array_that_is_really_too_short_is_still_refused():
    with pytest.raises(InputError, match=r"field 'item' = \[\]: Tuple should have at least 1"):
        validate(_Items, {"item": []})
    # one item, bad, where two are needed: both lines are true
    with pytest.raises(InputError) as info:
        validate(_Items, {"item": [{"width_mm": 1.0}], "pair": [{"width_mm": -1.0}]})
    lines = str(info.value).splitlines()
    assert lines[0].startswith("field 'pair.0.width_mm' = -1.0 mm") and len(lines) == 2
    assert "at least 2 items" in lines[1]


def test_a_campaign_file_with_one_bad_factor_gives_one_line(tmp_path):
    from soilbin.calibration.spec import load_campaign
    path = tmp_path / "c.toml"
    path.write_text('[[test]]\nid = "a"\ntest = "analytic_standin"\n[test.target]\n'
                    'value_deg = 30.0\n[[test.factor]]\nname = "restitution"\nlow = 0.0\n'
                    'high = 0.5\n', encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_campaign(path)
    assert str(info.value) == (f"{path}: test.0.factor.0: restitution: levels 0.0..0.5 [-] "
                               "leave the allowed range (0.0, 1.0]")
