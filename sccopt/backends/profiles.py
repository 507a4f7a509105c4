"""Solver profiles: TOML files naming a backend and its options (``solvers/NAME.toml``).

A profile has exactly two top-level keys besides an optional ``description``::

    backend = "highs"
    description = "HiGHS dual simplex, warm-started between MPC steps"
    [options]
    solver = "simplex"

Profiles are found by name in :data:`PROFILE_DIR` (the repository's top-level ``solvers/``
folder, installed with the package as ``sccopt/solver_profiles``) or given by path. Any other
top-level key is an error naming it; option names are checked by the backend.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sccopt.errors import SccoptInputError

#: Where profiles are looked up by name: ``sccopt/solver_profiles``, a link to the top-level
#: ``solvers/`` folder in a checkout, a copy of it in an installed package.
PROFILE_DIR = Path(__file__).resolve().parent.parent / "solver_profiles"
ALLOWED_KEYS = ("backend", "description", "options")


@dataclass(frozen=True)
class SolverProfile:
    """A loaded profile: ``backend`` (registry name), ``options`` (dict), ``description``, ``path``."""

    backend: str
    options: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    path: Path | None = None


def profile_path(spec: str | Path) -> Path | None:
    """The file a profile name or path refers to, or None if there is no such file."""
    path = Path(spec)
    if path.suffix == ".toml" or len(path.parts) > 1:
        return path if path.is_file() else None
    candidate = PROFILE_DIR / f"{spec}.toml"
    return candidate if candidate.is_file() else None


def available_profiles() -> list[str]:
    """Names of the profiles in :data:`PROFILE_DIR`."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml")) if PROFILE_DIR.is_dir() else []


def load_profile(spec: str | Path) -> SolverProfile:
    """Read and validate a profile given by name (in ``solvers/``) or by path.

    Raises
    ------
    SccoptInputError
        The file does not exist, is not valid TOML, lacks ``backend``, has an unknown top-level
        key, or ``options`` is not a table.
    """
    path = profile_path(spec)
    if path is None:
        raise SccoptInputError(f"solver profile {str(spec)!r} not found (no file {spec} and no "
                               f"{PROFILE_DIR / f'{spec}.toml'}); profiles: {', '.join(available_profiles())}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise SccoptInputError(f"solver profile {path}: invalid TOML ({error})") from None
    unknown = sorted(set(data) - set(ALLOWED_KEYS))
    if unknown:
        raise SccoptInputError(f"solver profile {path}: key {unknown[0]!r} is not allowed; "
                               f"allowed keys: {', '.join(ALLOWED_KEYS)}")
    backend = data.get("backend")
    if not isinstance(backend, str):
        raise SccoptInputError(f"solver profile {path}: backend = {backend!r}; a backend name (string) is required")
    options = data.get("options", {})
    if not isinstance(options, dict):
        raise SccoptInputError(f"solver profile {path}: options = {options!r}; a table is required")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SccoptInputError(f"solver profile {path}: description = {description!r}; a string is required")
    return SolverProfile(backend, dict(options), description, path)
