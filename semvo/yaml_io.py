"""Reading the YAML files that semvo is given (sequences' meta.yaml, calibrations, class tables,
configuration overrides): safely, and with problems described in one line.

Sequences come from other people, so aliases (`*name`) are refused: a few hundred bytes of
nested aliases expand into gigabytes ("billion laughs"). No file semvo writes uses them.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml


class _NoAliasLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses aliases before they are expanded."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not accepted", mark)
        return super().compose_node(parent, index)


def parse_yaml(text: str) -> object:
    """The document in `text` as plain Python objects (dicts, lists, str, numbers, None).

    Raises:
        ValueError: malformed YAML, or an alias; one line, e.g. "line 3, column 7: mapping
            values are not allowed here".
    """
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 (a SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        raise ValueError(f"{where}{exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise ValueError(" ".join(str(exc).split())) from None


def read_yaml(path: Path) -> object:
    """`parse_yaml` of the file at `path`.

    Raises:
        ValueError: the file cannot be read (the OS's reason), or as `parse_yaml`; one line.
    """
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ValueError("not a text file (it is not UTF-8)") from None
    except OSError as exc:
        raise ValueError(exc.strerror or str(exc)) from None
    return parse_yaml(text)


def parse_opencv_yaml(text: str) -> object:
    """`parse_yaml` of an OpenCV FileStorage file: its `%YAML:1.0` directive and its
    `!!opencv-matrix` tags, valid for OpenCV but not for a YAML 1.1 parser, are dropped first."""
    text = re.sub(r"^%YAML:\d\.\d\s*$", "", text, count=1, flags=re.MULTILINE)
    return parse_yaml(text.replace("!!opencv-matrix", ""))
