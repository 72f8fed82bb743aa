"""``include = [...]``: controller fragments (as ``delta-pin tune`` writes) a study takes in."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path

from ..exceptions import ConfigError
from .tables import table, unknown


def included_controllers(patterns: object, folder: Path) -> dict[str, tuple[Mapping, str]]:
    """The ``[controllers.*]`` tables of the files ``include`` names (globs, in order).

    Each label maps to its table and the file it came from (a later file's table replaces
    an earlier one's).
    """
    if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
        raise ConfigError("include", f"{patterns!r}; expected a list of file patterns")
    out: dict[str, tuple[Mapping, str]] = {}
    for i, pattern in enumerate(patterns):
        paths = sorted(folder.glob(pattern))
        if not paths:
            raise ConfigError(f"include[{i}]", f"{pattern!r} matches no file in {folder}")
        for path in paths:
            try:
                fragment = tomllib.loads(path.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
                raise ConfigError(f"include[{i}]", f"{path} is not valid TOML ({exc})") from None
            unknown(f"include[{i}] ({path.name})", fragment, {"controllers"})
            tables = table(f"{path.name}: controllers", fragment.get("controllers", {}))
            out.update({label: (entry, str(path)) for label, entry in tables.items()})
    return out
