"""Compiled-solver export: an MPC step's LP/QP as generated C, compiled to a shared library.

``export_compiled(problem, directory, backend)`` bakes ``P`` and ``A`` into a CasADi conic, generates
C, compiles it and writes ``manifest.json``; ``load_compiled(directory).solve(q=..., l=..., ...)``
solves with new vectors. See docs/compiled.md.
"""

from sccopt.codegen.build import BuildError, find_compiler
from sccopt.codegen.compiled import CompiledResult, CompiledSolver, Manifest, export_compiled, load_compiled
from sccopt.codegen.solver_function import EXPORTABLE_BACKENDS, NOT_EXPORTABLE, backend_options, solver_function

__all__ = [
    "EXPORTABLE_BACKENDS", "NOT_EXPORTABLE", "BuildError", "CompiledResult", "CompiledSolver", "Manifest",
    "backend_options", "export_compiled", "find_compiler", "load_compiled", "solver_function",
]
