"""What a scenario may not make SUMO do: write files. A scenario here only reads its inputs; a run
records what it needs in its own directory. Every input file is checked, the net included, at any
depth: SUMO options that write (wherever they are nested in the .sumocfg), elements whose
``file``/``output``/``dest`` would be written, device parameters that name an output file, includes
(whose content the checks could not see), DOCTYPEs (refused by the parser), and ids with control
characters (a newline in an id becomes a line of whatever file it is written to)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from hero_sumo.sim.sumo_options import READ_FILE_TAGS, WRITE_ATTRS, sumo_output_options

# what netconvert writes at the top level of a .net.xml; anything else there SUMO would load as an
# additional element (a detector, edge data: a file written, or, for some, SUMO crashing)
NET_ELEMENTS = {"location", "type", "edge", "tlLogic", "junction", "connection", "prohibition", "roundabout", "param",
                "restriction", "preference", "neigh", "walkingArea", "crossing", "stopOffset"}
CONTROL_CHARACTERS = set(map(chr, range(32))) | {"\x7f"}


def options_of(root: ET.Element) -> dict[str, str]:
    """Every option of a .sumocfg, at whatever depth it is written (SUMO reads a ``value`` nested
    inside another option's element as an option of its own)."""
    return {el.tag: el.get("value", "") for el in root.iter() if el is not root and "value" in el.attrib}


def writing_options(options: dict[str, str]) -> list[str]:
    writers = sumo_output_options()
    return sorted(k for k in options if k in writers)


def refusal(root: ET.Element, what: str) -> str | None:
    """Why a route, additional or net file may not be used, or None."""
    writers = sumo_output_options()
    for el in root.iter():
        if el.tag == "include":
            return (f"<include href=\"{el.get('href', '')}\">: an included file is not checked here; write its content "
                    f"into the {what} itself")
        attr = next((a for a in WRITE_ATTRS if a in el.attrib), None)
        if attr and el.tag not in READ_FILE_TAGS:
            return (f"<{el.tag} id=\"{el.get('id', '')}\"> would make SUMO write '{el.get(attr)}' ({attr}=); a scenario here "
                    f"only reads its inputs: remove the element or its {attr}")
        if el.tag == "param" and el.get("key", "") in writers:
            return (f"<param key=\"{el.get('key')}\"> would make SUMO write '{el.get('value', '')}' (a device's output); "
                    "a scenario here only reads its inputs: remove the parameter")
        for key in ("id", "type", "route"):
            value = el.get(key)
            if value is not None and CONTROL_CHARACTERS & set(value):
                return f"<{el.tag}> has a {key} with a control character ({value!r}); use printable characters"
    if what == "network file":
        extra = sorted({el.tag for el in root if el.tag not in NET_ELEMENTS})
        if extra:
            return (f"<{'>, <'.join(extra)}> is not part of a network (SUMO would load it as an additional element); "
                    "move it to an additional file or rebuild the net with netconvert")
    return None


def check(path: Path, root: ET.Element, what: str, error) -> None:
    """``error(path, reason)`` (the scenario module's ScenarioError) where ``root`` may not be used."""
    reason = refusal(root, what)
    if reason is not None:
        raise error(path, reason)
