"""The characters: figures as data files, and the registry of the ones that ship.

Every ``data/<name>.json`` in this package is a shipped character, registered by its file name
(``load_character("rex")``): adding one is adding a file. :func:`load_character` also takes the
path of any character file, its parsed JSON (a dict) or a spec object. The format is in
:mod:`bsr_gym.characters.files` and docs/characters.md.
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from bsr_gym.characters.articulated import ArticulatedSpec, Rod
from bsr_gym.characters.files import KINDS, CharacterFileError, read_character, spec_to_dict, write_character
from bsr_gym.characters.mass_spring import MassSpringSpec
from bsr_gym.characters.urdf import UrdfSpec

DATA = Path(__file__).parent / "data"
Spec = ArticulatedSpec | MassSpringSpec | UrdfSpec


def character_names() -> list[str]:
    """The names of the shipped characters."""
    return sorted(path.stem for path in DATA.glob("*.json"))


@functools.lru_cache(maxsize=None)
def _shipped(name: str) -> Spec:
    return read_character(DATA / f"{name}.json", where=f"character {name!r} ({DATA / name}.json)")


def load_character(character: Any, kinds: tuple[type, ...] = (ArticulatedSpec, MassSpringSpec, UrdfSpec)) -> Spec:
    """A character spec from a shipped name, a file path, a parsed file (dict) or a spec; ``kinds``
    are the spec classes the caller can use (another kind is a ValueError naming them)."""
    if isinstance(character, (ArticulatedSpec, MassSpringSpec, UrdfSpec)):
        spec = character
    elif isinstance(character, dict):
        spec = read_character(character)
    elif isinstance(character, (str, Path)) and str(character) in character_names():
        spec = _shipped(str(character))
    elif isinstance(character, (str, Path)) and (str(character).endswith(".json") or Path(character).exists()):
        spec = read_character(character)
    else:
        raise CharacterFileError(f"unknown character {character!r}; shipped: {', '.join(character_names())}, "
                                 "or the path of a character file (.json)")
    if not isinstance(spec, kinds):
        kind_of = {cls: kind for kind, cls in KINDS.items()}
        wanted = " or ".join(f"'{kind_of[k]}'" for k in kinds)
        raise CharacterFileError(f"character {spec.name!r} is of kind '{kind_of[type(spec)]}'; this env takes kind {wanted}")
    return spec


__all__ = ["KINDS", "ArticulatedSpec", "CharacterFileError", "MassSpringSpec", "Rod", "Spec", "UrdfSpec", "character_names",
           "load_character", "read_character", "spec_to_dict", "write_character"]
