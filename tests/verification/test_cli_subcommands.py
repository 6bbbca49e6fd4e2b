"""``soilbin COMMAND`` without the sub-command it needs: usage and one error line, exit 2.

(Here, beside ``soilbin verify``'s tests, because ``soilbin.cli`` has no test folder.)
"""

import pytest

from soilbin.cli import main


@pytest.mark.parametrize("command, metavar", [("doe", "SUBCOMMAND"), ("labtest", "TEST"),
                                              ("bench", "CASE")])
def test_a_missing_subcommand_is_an_error(capsys, command, metavar):
    with pytest.raises(SystemExit) as exc:
        main([command])
    assert exc.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"usage: soilbin {command} ")
    assert err[-1] == f"soilbin {command}: error: the following arguments are required: " \
                      f"{metavar}"


def test_plain_soilbin_prints_its_help(capsys):
    assert main([]) == 0
    assert "COMMAND" in capsys.readouterr().out
