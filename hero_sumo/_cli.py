"""What the commands share, and nothing of the package: one help formatter, so every command's
``--help`` keeps its description's layout and shows each option's default; the nearest valid name
for a mistyped one; the TOML reader of this Python."""

from __future__ import annotations

import argparse
import sys

if sys.version_info >= (3, 11):
    import tomllib  # noqa: F401 - the TOML reader the package uses
else:  # Python 3.10
    import tomli as tomllib  # noqa: F401


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """The description as written; each option's help ends with its default, where it has one
    that says something (not None, False or an empty list) and the help does not name it already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        silent = default is None or default is False or default is argparse.SUPPRESS or (isinstance(default, list) and not default)
        if "%(default)" in text or "default" in text.lower() or silent or isinstance(action, argparse._HelpAction):
            return text
        if action.option_strings or action.nargs in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"
        return text


def did_you_mean(name: str, valid) -> str:
    """`` (did you mean X?)`` for the closest of ``valid`` to a mistyped ``name``, else ``""``."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(v) for v in valid], n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def unknown_names(unknown, valid, what: str) -> str:
    """One line for names that are not among ``valid``: each with its nearest valid name, then
    the valid ones."""
    named = ", ".join(f"{u}{did_you_mean(u, valid)}" for u in sorted(unknown))
    return f"unknown {what} {named}; valid: {', '.join(sorted(valid))}"


_KINDS = {int: "a whole number", str: "a string", dict: "a table", list: "a list of strings"}


def table_problem(d: dict, keys: dict, prefix: str = "") -> str | None:
    """What is wrong with a TOML table ``d`` whose keys and types are ``keys`` (name -> int, str,
    dict or list of strings), as one line naming the key (``prefix`` before it); None if nothing."""
    unknown = set(d) - set(keys)
    if unknown:
        return unknown_names({prefix + k for k in unknown}, [prefix + k for k in keys], "key(s)")
    for key, kind in keys.items():
        value = d.get(key)
        if key in d and (not isinstance(value, kind) or isinstance(value, bool)
                         or (kind is list and not all(isinstance(x, str) for x in value))):
            return f"{prefix}{key} must be {_KINDS[kind]}, got {value!r}"
    return None
