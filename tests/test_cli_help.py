"""``softact --help`` and every subcommand's ``--help`` print plain text (no reStructuredText)."""

import re
import subprocess
import sys

import pytest

from softact.cli import COMMANDS, main

# inline literals, roles (:func:`x`), emphasis markers and interpreted text
RST = re.compile(r"``|:[a-z]+:`|`[^`\s][^`]*`_?|\*\*")


def _help(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_top_level_help_is_plain_and_lists_every_command():
    out = subprocess.run([sys.executable, "-m", "softact", "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert not RST.search(out), out
    assert "python -m softact" in out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_subcommand_help_is_plain(name, capsys):
    out = _help([name, "--help"], capsys)
    assert out.startswith(f"usage: softact {name}")
    assert not RST.search(out), out


def test_pattern_catches_rst():
    assert RST.search("The ``softact`` command") and RST.search("see :func:`fit`")
    assert not RST.search("fit a model (seed 000 Eq. 5) to a log; 'softact X --help'")
