"""What the installed SUMO is and accepts: its binaries (from the eclipse-sumo wheel, else
SUMO_HOME), every option it knows, and which of them, or of the elements of route and additional
files, make it write a file (a scenario may not)."""

from __future__ import annotations

import functools
import os
import re
import subprocess
import tempfile
import xml.etree.ElementTree as ET

# --------------------------------------------------------------------------------------------
# SUMO binaries and options


def sumo_binary(name: str = "sumo") -> str:
    """Path of a SUMO tool (sumo, netconvert, ...) from the eclipse-sumo wheel, else from PATH."""
    try:
        import sumo  # the eclipse-sumo wheel

        candidate = os.path.join(sumo.SUMO_HOME, "bin", name)
        if os.path.exists(candidate):
            return candidate
    except ImportError:
        pass
    home = os.environ.get("SUMO_HOME")
    if home and os.path.exists(os.path.join(home, "bin", name)):
        return os.path.join(home, "bin", name)
    return name


@functools.lru_cache(maxsize=1)
def _sumo_template() -> ET.Element:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "template.xml")
        subprocess.run([sumo_binary("sumo"), "--save-template", out], check=True, capture_output=True, timeout=60)
        return ET.parse(out).getroot()  # SUMO's own file


def _names(opt: ET.Element) -> set[str]:
    return {opt.tag, *opt.get("synonymes", "").split()}


@functools.lru_cache(maxsize=1)
def known_sumo_options() -> frozenset[str]:
    """Every option name (and synonym) the installed SUMO accepts, read from its own template."""
    return frozenset(n for section in _sumo_template() for opt in section for n in _names(opt))


_WRITES = re.compile(r"^(saves?|writes?|record|prefix for network states|files for network states|the filename to output)\b",
                     re.IGNORECASE)


@functools.lru_cache(maxsize=1)
def sumo_output_options() -> frozenset[str]:
    """The options (and synonyms) that make SUMO write a file, from its template's help texts: a
    FILE option that saves, writes or records (every ``*-output``, the logs, ``save-*``), and the
    devices' output file names."""
    out: set[str] = set()
    for section in _sumo_template():
        for opt in section:
            kind, text = opt.get("type", ""), opt.get("help", "")
            writes = kind == "FILE" and (bool(_WRITES.match(text)) or opt.tag.endswith(("-output", ".output")))
            device_file = kind == "STR" and "output" in text.lower() and "filename" in text.lower()
            renames = kind == "STR" and "applied to all output files" in text  # output-prefix, output-suffix
            if writes or device_file or renames:
                out |= _names(opt)
    return frozenset(out)


# elements of route and additional files that write where their file/output/dest attribute says
# (detectors, edge and lane data, probes, calibrators, timed events); rerouter's and variable speed
# signs' ``file`` is an input
READ_FILE_TAGS = {"rerouter", "variableSpeedSign", "include"}
WRITE_ATTRS = ("file", "output", "dest")
