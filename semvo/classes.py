"""The class table (id, name, colour, dynamic): data in sequences/classes.yaml, read by every part."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semvo.errors import SequenceError
from semvo.yaml_io import read_yaml

DEFAULT_CLASSES_FILE = Path(__file__).resolve().parents[1] / "sequences" / "classes.yaml"
UNKNOWN_LABEL = 255


@dataclass(frozen=True)
class SemanticClass:
    """One label class: `id` in label maps, lowercase `name`, RGB `color`, `dynamic` if it moves."""

    id: int
    name: str
    color: tuple[int, int, int]
    dynamic: bool


class ClassTable:
    """An ordered set of classes with unique ids (0..254) and names."""

    def __init__(self, classes: list[SemanticClass], source: str = "<classes>"):
        ids = [c.id for c in classes]
        names = [c.name for c in classes]
        if len(set(ids)) != len(ids) or len(set(names)) != len(names):
            raise SequenceError(f"{source}: class ids and names must be unique")
        self.classes = list(classes)
        self.source = source
        self._by_name = {c.name: c for c in classes}
        self._by_id = {c.id: c for c in classes}

    @classmethod
    def from_entries(cls, entries, source: str) -> ClassTable:
        """Validate a YAML list of {id, name, color, dynamic} mappings."""
        if not isinstance(entries, list) or not entries:
            raise SequenceError(f"{source}: 'classes' must be a non-empty list")
        classes = []
        for index, entry in enumerate(entries):
            where = f"{source}: classes[{index}]"
            if not isinstance(entry, dict):
                raise SequenceError(f"{where} must be a mapping with id, name, color, dynamic")
            missing = {"id", "name", "color"} - set(entry)
            if missing:
                raise SequenceError(f"{where} lacks {', '.join(sorted(missing))}")
            unknown = set(entry) - {"id", "name", "color", "dynamic"}
            if unknown:
                raise SequenceError(f"{where} has unknown key(s) {', '.join(sorted(unknown))}")
            class_id, name, color = entry["id"], entry["name"], entry["color"]
            if not isinstance(class_id, int) or isinstance(class_id, bool) or not 0 <= class_id < 255:
                raise SequenceError(f"{where}: id must be an integer in 0..254, got {class_id!r}")
            if not isinstance(name, str) or not name or name != name.lower():
                raise SequenceError(f"{where}: name must be a lowercase string, got {name!r}")
            if (not isinstance(color, list) or len(color) != 3
                    or not all(isinstance(v, int) and 0 <= v <= 255 for v in color)):
                raise SequenceError(f"{where}: color must be [r, g, b] integers 0..255, got {color!r}")
            dynamic = entry.get("dynamic", False)
            if not isinstance(dynamic, bool):
                raise SequenceError(f"{where}: dynamic must be true or false, got {dynamic!r}")
            classes.append(SemanticClass(class_id, name, tuple(color), dynamic))
        return cls(classes, source)

    @classmethod
    def load(cls, path: str | Path = DEFAULT_CLASSES_FILE) -> ClassTable:
        """Read a class table file (a mapping with a `classes:` list)."""
        path = Path(path)
        try:
            data = read_yaml(path)
        except ValueError as exc:
            raise SequenceError(f"{path}: cannot read the class table ({exc})") from exc
        if not isinstance(data, dict) or "classes" not in data:
            raise SequenceError(f"{path}: expected a mapping with a 'classes' list")
        return cls.from_entries(data["classes"], str(path))

    def __len__(self) -> int:
        return len(self.classes)

    def __iter__(self):
        return iter(self.classes)

    def __getitem__(self, name: str) -> SemanticClass:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"unknown class '{name}' in {self.source}") from None

    def by_id(self, class_id: int) -> SemanticClass | None:
        return self._by_id.get(int(class_id))

    def foreign_ids(self, counts: np.ndarray) -> list[int]:
        """The ids with pixels in `counts` ([256] pixels per label id) that are neither a class
        of this table nor unknown (255), ascending."""
        return [int(i) for i in np.flatnonzero(counts) if i != UNKNOWN_LABEL and i not in self._by_id]

    def palette(self) -> np.ndarray:
        """[256, 3] uint8 RGB colour of every label id (black for unused ids and 255)."""
        palette = np.zeros((256, 3), dtype=np.uint8)
        for c in self.classes:
            palette[c.id] = c.color
        return palette
