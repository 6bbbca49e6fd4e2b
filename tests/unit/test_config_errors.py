"""Config error formatting: one bad item of a tuple array gives its own line only; array
items are checked like scalars; a too-short array is a length error."""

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


class _Arrays(ConfigModel):
    velocity: tuple[float, float, float] = field((0.0, 0.0, 0.0), unit="m/s")
    centres: list[tuple[float, float, float]] = field([], unit="m")
    fractions: tuple[float, ...] | None = field(None)
    flags: list[bool] = field([])


@pytest.mark.parametrize("data, line", [
    # each used to be coerced: "0.1" -> 0.1, true -> 1.0
    ({"velocity": ["0.1", 0, 0]}, "field 'velocity.0' = '0.1': must be a number in m/s, "
     "without quotes or unit"),
    ({"velocity": [0.1, True, 0]}, "field 'velocity.1' = True: must be a number in m/s, "
     "without quotes or unit"),
    ({"centres": [[0, 0, 0], [0, True, 0]]}, "field 'centres.1.1' = True: must be a number "
     "in m, without quotes or unit"),
    ({"fractions": [1, "0.5"]}, "field 'fractions.1' = '0.5': must be a number, without "
     "quotes or unit"),
    ({"flags": [True, 1]}, "field 'flags.1' = 1: must be true or false"),
    # used to be "missing required field 'velocity.2'"
    ({"velocity": [0.1, 0]}, "field 'velocity' = [0.1, 0]: needs 3 numbers, got 2"),
    ({"centres": [[0, 0]]}, "field 'centres.0' = [0, 0]: needs 3 numbers, got 2"),
])
def test_array_items_are_checked_like_scalars(data, line):
    with pytest.raises(InputError) as info:
        validate(_Arrays, data, source="c.toml")
    assert str(info.value) == f"c.toml: {line}"


def test_arrays_of_plain_numbers_and_switches_pass():
    config = validate(_Arrays, {"velocity": [0.1, 0, 0], "centres": [[1, 2, 3]],
                                "fractions": [1, 0.5], "flags": [True, False]})
    assert config.velocity == (0.1, 0.0, 0.0) and config.centres == [(1.0, 2.0, 3.0)]


def test_a_repose_config_with_quoted_fractions_names_each_item(tmp_path):
    from soilbin.labtests.config import load_repose_config
    path = tmp_path / "r.toml"
    path.write_text('[mix]\nfractions = ["1", true, 0.5]\n', encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_repose_config(path)
    assert str(info.value).splitlines() == [
        f"{path}: field 'mix.fractions.0' = '1': must be a number, without quotes or unit",
        f"{path}: field 'mix.fractions.1' = True: must be a number, without quotes or unit"]


def test_a_toml_file_with_a_byte_order_mark_loads(tmp_path):
    # Windows Notepad's UTF-8 starts with one; it was refused as "not a valid TOML file"
    from soilbin.config import load_toml
    path = tmp_path / "v.toml"
    path.write_bytes(b"\xef\xbb\xbfvelocity = [0.1, 0, 0]\n")
    assert load_toml(path, _Arrays).velocity == (0.1, 0.0, 0.0)
