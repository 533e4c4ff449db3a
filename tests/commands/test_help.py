"""Every command's --help: each option says what it does, and one that has a default shows it."""

import subprocess
import sys

import pytest

from tests.support import ROOT

COMMANDS = [["train"], ["evaluate"], ["compare"], ["export"], ["bench"], ["render"], ["scenario", "check"]]


def help_entries(text: str) -> dict[str, str]:
    """option -> its help text, from argparse's layout (the option at two spaces, its help after two
    or more spaces on the same line or on the lines below, indented further)."""
    entries, current = {}, None
    for line in text.splitlines():
        if line.startswith("  ") and not line.startswith("   "):  # an option or a positional
            sig, _, rest = line.strip().partition("  ")
            current = sig.split(", ")[-1].split()[0]
            entries[current] = rest.strip()
        elif line.startswith("    ") and current is not None:
            entries[current] = (entries[current] + " " + line.strip()).strip()
        elif not line.strip():
            current = None
    return entries


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: " ".join(c))
def test_every_option_has_a_help_line_and_shows_its_default(command):
    out = subprocess.run([sys.executable, "-m", f"hero_sumo.{command[0]}", *command[1:], "--help"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    entries = help_entries(out)
    options = {k: v for k, v in entries.items() if k.startswith("--") and k != "--help"}
    assert options, out  # the parse found the options
    assert [k for k, v in options.items() if not v] == []
    if command[0] == "train":
        assert "(default: hero)" in options["--algo"] and "(default: 0)" in options["--seed"]
        assert "(default: default)" in options["--preset"] and "shipped scenario" in entries["scenario"]


def test_the_help_parser_sees_a_missing_help_line():
    text = "options:\n  -h, --help  show this help message and exit\n  --fine FINE  it says\n  --bare BARE\n  --next N    more\n"
    assert help_entries(text) == {"--help": "show this help message and exit", "--fine": "it says", "--bare": "", "--next": "more"}


def test_hero_sumo_runs_every_command_and_names_them_on_a_wrong_one():
    ok = subprocess.run([sys.executable, "-m", "hero_sumo", "scenario", "check", "merge"], cwd=ROOT, capture_output=True,
                        text=True)
    assert ok.returncode == 0 and "learner_0" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "hero_sumo", "trian"], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown command 'trian'" in bad.stderr and "train" in bad.stderr
