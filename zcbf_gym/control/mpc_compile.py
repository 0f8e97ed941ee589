"""Compiled evaluation of the MPC's NLP functions, built once per machine and cached on disk.

The backup MPC's solve time is mostly the evaluation of the Lagrangian Hessian and the
constraint Jacobian in CasADi's SX virtual machine (:mod:`mpc_model`). The same functions
compiled to C run about 2.5x faster for the whole solve (8 obstacle slots, horizon 20:
6.2 -> 2.4 ms CPU per warm solve, ``gcc -O1``), and give the same numbers bit for bit: the
generated C performs the virtual machine's operations in the same order, and
``-ffp-contract=off`` forbids fusing a multiply and an add (which rounds differently).

CasADi's own ``jit`` option compiles again for every solver instance (~35 s at 8 slots),
i.e. for every env and every evaluated episode. Here the shared library is written to a
cache directory under a key that hashes what decides the generated code (the NLP graph,
the solver and its options, the CasADi version and the compiler flags), so it is built once
and then loaded in about a millisecond by every process. The solver is given the loaded
functions through ``nlpsol``'s ``cache`` option (the functions it would otherwise generate).

Where: ``$ZCBF_GYM_MPC_CACHE`` if set (empty or ``off``: no compiled functions at all),
else ``$XDG_CACHE_HOME/zcbf_gym/mpc`` (``~/.cache/zcbf_gym/mpc``). Any failure (no compiler,
a read-only directory) leaves the interpreted functions in place and is logged.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

logger = logging.getLogger(__name__)

CACHE_VARIABLE = "ZCBF_GYM_MPC_CACHE"
COMPILER_FLAGS = ("-O1", "-fPIC", "-shared", "-ffp-contract=off")
# The compiler's own time limit [s]: a build at 8 slots took ~35 s on a loaded machine.
_COMPILE_TIMEOUT = 900.0


def cache_dir() -> Path | None:
    """The directory of the compiled functions, or None when they are switched off."""
    configured = os.environ.get(CACHE_VARIABLE)
    if configured is not None:
        return None if configured.strip().lower() in ("", "off") else Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "zcbf_gym" / "mpc"


def problem_key(nlp: dict[str, ca.SX], solver: str, options: dict) -> str:
    """The hash that names one problem's compiled functions (module docstring)."""
    graph = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()
    digest = hashlib.sha256()
    for part in (ca.__version__, " ".join(COMPILER_FLAGS), solver,
                 json.dumps(options, sort_keys=True, default=str), graph):  # fmt: skip
        digest.update(part.encode())
        digest.update(b"\0")
    return "mpc_" + digest.hexdigest()[:32]  # a C identifier: the generated file's name


def oracle_names(solver: ca.Function) -> list[str]:
    """The NLP functions (``nlp_f``, ``nlp_hess_l``, ...) that ``solver`` evaluates."""
    return sorted(name for name in solver.get_function() if name.startswith("nlp_"))


def load_compiled(key: str) -> dict[str, ca.Function] | None:
    """The cached compiled functions of ``key`` (None: not built, or switched off)."""
    directory = cache_dir()
    if directory is None:
        return None
    library = directory / f"{key}.so"
    names_file = directory / f"{key}.json"
    if not (library.is_file() and names_file.is_file()):
        return None
    return _load(str(library), tuple(json.loads(names_file.read_text())))


@functools.lru_cache(maxsize=32)
def _load(library: str, names: tuple[str, ...]) -> dict[str, ca.Function] | None:
    try:
        return {name: ca.external(name, library) for name in names}
    except RuntimeError:
        logger.warning("could not load the compiled MPC functions %s", library, exc_info=True)
        return None


def build_compiled(key: str, solver: ca.Function) -> dict[str, ca.Function] | None:
    """Generate C for ``solver``'s NLP functions, compile it under ``key`` and load it.

    None (logged) when the cache is switched off or the build fails. Concurrent builders
    of one key are safe: each writes its own temporary files and renames them into place.
    """
    directory = cache_dir()
    compiler = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if directory is None or compiler is None:
        return None
    names = oracle_names(solver)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory) as scratch:
            source = Path(scratch) / f"{key}.c"
            generator = ca.CodeGenerator(source.name, {"with_header": False})
            for name in names:
                generator.add(solver.get_function(name))
            generator.generate(scratch + os.sep)
            library = Path(scratch) / f"{key}.so"
            subprocess.run([compiler, *COMPILER_FLAGS, str(source), "-o", str(library), "-lm"],
                           check=True, capture_output=True, timeout=_COMPILE_TIMEOUT)  # fmt: skip
            names_file = Path(scratch) / f"{key}.json"
            names_file.write_text(json.dumps(names))
            os.replace(library, directory / library.name)
            os.replace(names_file, directory / names_file.name)  # last: marks it complete
    except (OSError, subprocess.SubprocessError, RuntimeError):
        logger.warning("could not build the compiled MPC functions", exc_info=True)
        return None
    return load_compiled(key)
