"""Compile CasADi-generated C into a shared library that links CasADi's bundled solver libraries.

The generated code of ``osqp``, ``highs`` and ``daqp`` calls the solver's C API; the headers and
shared libraries ship inside the ``casadi`` Python package (``casadi/include``, ``casadi/lib*.so``),
so the library is linked against that folder with an rpath to it: it loads without
``LD_LIBRARY_PATH`` as long as that casadi installation stays where it is. ``qrqp`` is CasADi's own
active-set solver and generates self-contained C (only libm).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import casadi

from sccopt.errors import SccoptError, SccoptInputError

#: Optimisation flags every library is compiled with (plus the include, library and rpath flags).
BASE_FLAGS = ("-O2", "-fPIC", "-shared")

#: Solver libraries (in the casadi package folder) and extra include folders each backend needs.
_BACKEND_LINK = {
    "qrqp": ((), ()),
    "osqp": (("osqp",), ()),
    "highs": (("highs",), ("highs",)),
    "daqp": (("daqp",), ()),
}

_DEFAULT_COMPILERS = ("cc", "gcc", "clang")


class BuildError(SccoptError):
    """The C compiler ran but did not produce the library (its output is in the message)."""


def casadi_folder() -> Path:
    """The folder of the installed ``casadi`` package (holds ``include/`` and the solver libraries)."""
    return Path(casadi.__file__).resolve().parent


def library_suffix() -> str:
    """File suffix of a shared library on this platform."""
    return ".dylib" if sys.platform == "darwin" else ".so"


def find_compiler(compiler: str | None = None) -> list[str]:
    """The C compiler command as an argument list.

    Parameters
    ----------
    compiler : str, optional
        A compiler command (``"gcc"``, ``"/usr/bin/clang"``, ``"gcc -m64"``). Without it the ``CC``
        environment variable is used, else the first of ``cc``, ``gcc``, ``clang`` on ``PATH``.

    Raises
    ------
    SccoptInputError
        If the chosen compiler (or, with no choice made, any of the defaults) is not found.
    """
    if compiler is None and os.environ.get("CC"):
        compiler, source = os.environ["CC"], "the CC environment variable"
    else:
        source = "compiler="
    if compiler is None:
        for candidate in _DEFAULT_COMPILERS:
            if shutil.which(candidate):
                return [shutil.which(candidate)]
        raise SccoptInputError(
            f"no C compiler found: none of {', '.join(_DEFAULT_COMPILERS)} is on PATH; install gcc or clang, "
            "or pass compiler= (or set CC) to a C compiler command")
    parts = shlex.split(str(compiler))
    found = shutil.which(parts[0]) if parts else None
    if found is None:
        raise SccoptInputError(
            f"C compiler {compiler!r} (from {source}) was not found on PATH; pass compiler= (or set CC) "
            "to an installed C compiler such as gcc or clang")
    return [found, *parts[1:]]


def compile_command(compiler: list[str], source: str, output: str, backend: str) -> tuple[list[str], list[str]]:
    """``(command, flags)`` that build ``output`` from ``source`` (names relative to the build folder).

    ``flags`` are the command without the compiler and the file names: the optimisation flags of
    :data:`BASE_FLAGS`, CasADi's include folder, and for solver plugins ``-L``/rpath to the casadi
    package folder and the solver library.
    """
    folder = casadi_folder()
    libraries, includes = _BACKEND_LINK[backend]
    before = [*BASE_FLAGS, f"-I{folder / 'include'}", *(f"-I{folder / 'include' / extra}" for extra in includes)]
    after = [f"-L{folder}", f"-Wl,-rpath,{folder}", *(f"-l{lib}" for lib in libraries)] if libraries else []
    after.append("-lm")
    return [*compiler, *before, source, "-o", output, *after], [*before, *after]


def compile_shared(command: list[str], folder: Path, output: str, timeout: float = 600.0) -> None:
    """Run ``command`` in ``folder``; raise :class:`BuildError` with the compiler's output if ``output`` is not made."""
    try:
        done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=timeout, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"running the C compiler failed: {exc}; command: {shlex.join(command)}") from exc
    if done.returncode != 0 or not (folder / output).exists():
        tail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-20:])
        raise BuildError(f"the C compiler exited with status {done.returncode}; command: {shlex.join(command)}\n"
                         f"{tail}")
