"""The optional compiled build: the loop's hot modules compiled to C extensions by mypyc.

The project is pure Python, and the pure build is the reference: every test runs on it. For
speed, :func:`build` copies the five packages into a separate tree (``build/compiled`` by
default) and compiles :data:`MODULES` there with mypyc (it ships with mypy; it needs a C
compiler and the Python headers). Putting that tree first on the path
(``PYTHONPATH=build/compiled``) runs the same code compiled; the editable install and the
source tree are never touched, so no stale ``.so`` can shadow a source file that was edited.

The tree records, in ``MANIFEST``, the SHA-256 of every source file it was built from.
:func:`check_fresh` (``hil`` calls it at start-up, and the test suite too) refuses to run a
tree whose sources have changed since: a stale build would run old code under a new name.

Compiled and pure builds give the same trace (``trace_sha256``): the bench checks it, and
``tests/hil/test_compiled.py`` builds the tree and compares them where a compiler exists.

Writing code that compiles well (measured with ``valgrind --tool=callgrind`` on the loop:
instruction counts do not depend on how busy the machine is):

* a module-level name read on the hot path is bound ``Final`` (``_Status: Final = Status``,
  ``_heappush: Final = heapq.heappush``, enum members): compiled, a ``Final`` name is a C
  static, any other global (an imported class included) a dict lookup on every use;
* a component copies the config numbers it reads every tick into plain attributes at
  ``reset``: a pydantic attribute goes through the model's ``__getattr__`` hook;
* msgspec structs are built positionally, and rounding uses the generated ``_rne``
  (``round`` dispatches through ``__round__``);
* a record built every tick is a frozen msgspec Struct, not a frozen dataclass: the
  dataclass's generated ``__init__`` is interpreted Python even in a compiled module. Such
  Structs live in interpreted modules (``pc_controller/wbc/results.py``,
  ``estimation/types.py``): mypyc drops class keywords (``frozen=True``);
* reading several fields of a Struct: one ``msgspec.structs.astuple`` call (each attribute
  read is a generic lookup when compiled);
* locals that hold numbers are annotated (``sent: int = key[0]``; the generated unpackers
  type their raw values): an untyped local is a boxed object and its arithmetic generic;
* no Python-level numpy wrapper on the hot path: ``np.logical_and.reduce(x)`` for
  ``x.all()``, ``np.add.reduce`` for ``x.sum()``, ``a[:] = b`` for ``np.copyto`` (a
  dispatcher), ``np.minimum(np.maximum())`` for ``np.clip``; ``np.triu`` cost 16 µs per tick.
  A census of the interpreted calls that remain (``sys.setprofile`` on a run of the compiled
  tree: only interpreted frames report ``call``) finds them;
* small vectors are fixed-size tuples typed as such (``tuple[float, float, float]``,
  :mod:`pc_controller.estimation.vec`): compiled, they pass between functions unboxed, and a
  3×3 times 3-vector costs ~70 ns against ~640 ns on lists and ~1.5 µs on tuples typed as
  ``Sequence`` (the estimators' steps went from ~480 k to ~300 k instructions);
* the class of a message is tested with ``type(x) is C`` where the producer makes exactly
  ``C``: a *failed* ``isinstance`` against a msgspec Struct class costs ~0.2 µs (its
  metaclass's ``__instancecheck__``);
* a ``.tolist()`` result used in arithmetic is annotated (``q: list[float] = a.tolist()``):
  it is ``Any``, and arithmetic on ``Any`` is generic even when compiled (the WBC's
  joint-limit test went from ~42 k to a few k instructions with the annotation alone);
* ufuncs keep their ``out=`` keyword: passing ``out`` positionally is faster interpreted but
  cost 44 % more instructions compiled (the actuators' substep, measured).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bus.errors import HilError
from hil.compiled_checks import class_keywords, interpreted_subclasses

PACKAGES = ("bus", "plant", "boards", "pc_controller", "hil")
MANIFEST = "hil-compiled-manifest.json"
_HERE = Path(__file__).resolve().parent.parent  # the source tree, or a compiled tree
LINKED = ("configs",)  # source-tree folders the packages read, linked into the tree
_PRODUCTS = {".so", ".c", ".pyc", ".o"}

#: The modules compiled: the per-tick path of both lockstep runtimes (CAN model and endpoint,
#: codecs, firmware, plant glue and actuators, PC loops, runtime nodes, trace). Everything
#: else stays interpreted in the compiled tree too (configs, CLI, experiments, telemetry).
MODULES = (
    "bus.can_bus_model",
    "bus.can_endpoint",
    "bus.can_memory",
    "bus.can_message",
    "bus.clock",
    "bus.codec",
    "bus.codec_generated",
    "bus.link",
    "boards.firmware",
    "boards.host",
    "boards.joint_filter",
    "boards.torque_laws",
    "plant.actuator",
    "plant.actuator_array",
    "plant.coman_plant",
    "plant.coman_sensors",
    "plant.native",
    "plant.hand",
    "plant.imu",
    "plant.push",
    "plant.sensors",
    "plant.single_joint",
    "plant.ticked",
    "pc_controller.body_references",
    "pc_controller.injection",
    "pc_controller.body_state",
    "pc_controller.estimation.chains",
    "pc_controller.estimation.common",
    "pc_controller.estimation.cop",
    "pc_controller.estimation.imu",
    "pc_controller.estimation.kinematic",
    "pc_controller.estimation.rotations",
    "pc_controller.estimation.stage1",
    "pc_controller.estimation.stage2",
    "pc_controller.estimation.staged",
    "pc_controller.estimation.vec",
    "pc_controller.joint_state",
    "pc_controller.outer_pid",
    "pc_controller.single_joint",
    "pc_controller.trajectory",
    "pc_controller.robot",
    "pc_controller.wbc.controller",
    "pc_controller.wbc.qp",
    "pc_controller.wbc.solver",
    "pc_controller.wbc.tasks",
    "pc_controller.wbc.trajectories",
    "pc_controller.whole_body",
    "hil.runtime.topology",
    "hil.runtime.inprocess",
    "hil.runtime.nodes",
    "hil.runtime.ports",
    "hil.trace",
)


class CompiledBuildError(HilError):
    """The compiled build could not be made (no compiler, no mypyc, a module mypyc rejects)."""


def on_path_but_unused() -> Path | None:
    """A compiled tree named on ``PYTHONPATH`` that this interpreter did not import from (the
    working directory came first: run with ``PYTHONSAFEPATH=1``, or not from the sources)."""
    for p in os.environ.get("PYTHONPATH", "").split(os.pathsep):
        if p and (Path(p) / MANIFEST).exists() and Path(p).resolve() != _HERE:
            return Path(p)
    return None


class StaleCompiledBuildError(HilError):
    """The compiled tree on the path was built from other sources than the ones here."""


@dataclass(frozen=True)
class BuildStatus:
    """What the running interpreter imported: compiled modules or pure Python."""

    tree: Path | None  # the compiled tree the packages come from, or None (pure build)
    compiled_modules: tuple[str, ...]  # modules of MODULES loaded from an extension

    @property
    def compiled(self) -> bool:
        return bool(self.compiled_modules)

    def as_dict(self) -> dict[str, Any]:
        return {
            "build": "compiled" if self.compiled else "pure",
            "tree": None if self.tree is None else str(self.tree),
            "compiled_modules": list(self.compiled_modules),
        }


def _source_files(root: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every source and data file of :data:`PACKAGES` under
    ``root`` (build products and caches left out)."""
    out: dict[str, str] = {}
    for pkg in PACKAGES:
        for p in sorted((root / pkg).rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix not in _PRODUCTS:
                out[p.relative_to(root).as_posix()] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def status() -> BuildStatus:
    """Which build this interpreter runs (imports :data:`MODULES` to find out)."""
    tree = Path(importlib.import_module("hil").__file__ or "").resolve().parent.parent
    compiled = []
    for name in MODULES:
        f = importlib.import_module(name).__file__ or ""
        if not f.endswith(".py"):
            compiled.append(name)
    return BuildStatus(tree if (tree / MANIFEST).exists() else None, tuple(compiled))


def _source_root() -> Path:
    """The source tree: this one, or the one a compiled tree was built from."""
    manifest = _HERE / MANIFEST
    return Path(json.loads(manifest.read_text())["source_root"]) if manifest.exists() else _HERE


SOURCE_ROOT = _source_root()
DEFAULT_OUT = SOURCE_ROOT / "build" / "compiled"


def check_fresh(tree: Path | None = None) -> None:
    """Raise :class:`StaleCompiledBuildError` if ``tree`` (default: the tree this ``hil`` was
    imported from, if it is a compiled one) was built from sources that have changed since."""
    if tree is None:
        tree = _HERE
    manifest_path = tree / MANIFEST
    if not manifest_path.exists():
        return
    manifest = json.loads(manifest_path.read_text())
    src = Path(manifest["source_root"])
    if not src.is_dir():
        return  # an installed tree with no sources beside it: nothing to be stale against
    now = _source_files(src)
    then: dict[str, str] = manifest["files"]
    changed = sorted(f for f in now.keys() | then.keys() if now.get(f) != then.get(f))
    if changed:
        shown = ", ".join(changed[:5]) + (
            f" and {len(changed) - 5} more" if len(changed) > 5 else ""
        )
        raise StaleCompiledBuildError(
            f"the compiled tree {tree} was built from older sources ({shown} changed since): "
            f"rebuild it with `make fast` (or `hil compile`), or drop it from PYTHONPATH"
        )


def compiler_status() -> tuple[bool, str]:
    """Whether this machine can build the tree: mypyc importable, a C compiler, Python.h."""
    try:
        importlib.import_module("mypyc.build")
    except ImportError as e:
        return False, f"mypyc is not installed ({e}); `pip install mypy`"
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(cc) is None:
        return False, f"no C compiler ({cc!r} not found on PATH)"
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").exists():
        return False, f"no Python headers ({include / 'Python.h'} missing)"
    return True, "ok"


_SETUP = """
import sys
from setuptools import setup
from mypyc.build import mypycify
paths = sys.argv[1:]
sys.argv = [sys.argv[0], "build_ext", "--inplace"]
flags = ["--config-file", "mypy-compiled.ini", *paths]
setup(name="humanoid_hil_compiled", ext_modules=mypycify(
    flags, opt_level="3", multi_file=True, target_dir="_mypyc"))
"""

_MYPY_INI = """[mypy]
python_version = {py}
ignore_missing_imports = True
check_untyped_defs = True
warn_unused_ignores = False
plugins = pydantic.mypy
"""


def build(out: Path = DEFAULT_OUT, sources: Path = SOURCE_ROOT) -> Path:
    """Copy :data:`PACKAGES` from ``sources`` into ``out`` and compile :data:`MODULES` there.
    The old tree is replaced only once the new one is complete. Returns ``out``."""
    ok, why = compiler_status()
    if not ok:
        raise CompiledBuildError(f"cannot build the compiled tree: {why}")
    bad = [
        c
        for m in MODULES
        for c in class_keywords((sources / (m.replace(".", "/") + ".py")).read_text(), m)
    ]
    bad_subclasses = interpreted_subclasses(sources, MODULES, PACKAGES)
    if bad_subclasses:
        raise CompiledBuildError(
            f"{', '.join(bad_subclasses)}: an interpreted class cannot inherit from a compiled "
            "one; compile the subclass's module too, or drop the base's module from MODULES"
        )
    if bad:
        raise CompiledBuildError(
            f"mypyc would drop the class keywords of {', '.join(bad)}: move those classes "
            "to a module that is not compiled (bus/messages.py), or drop the module from MODULES"
        )
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".compiled-", dir=out.parent))
    try:
        ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.c")
        for pkg in PACKAGES:
            shutil.copytree(sources / pkg, stage / pkg, ignore=ignore)
        for name in LINKED:
            (stage / name).symlink_to((sources / name).resolve(), target_is_directory=True)
        files = _source_files(stage)
        py = f"{sys.version_info.major}.{sys.version_info.minor}"
        (stage / "mypy-compiled.ini").write_text(_MYPY_INI.format(py=py))
        (stage / "_setup_compiled.py").write_text(_SETUP)
        paths = [m.replace(".", "/") + ".py" for m in MODULES]
        env = {**os.environ, "PYTHONPATH": str(stage)}
        proc = subprocess.run(
            [sys.executable, "_setup_compiled.py", *paths],
            cwd=stage, env=env, capture_output=True, text=True,
        )  # fmt: skip
        if proc.returncode != 0:
            tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-25:])
            raise CompiledBuildError(f"mypyc failed to build the compiled tree:\n{tail}")
        check_imports(stage)
        for junk in ("_mypyc", "build", "_setup_compiled.py", "mypy-compiled.ini", ".mypy_cache"):
            p = stage / junk
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        for c in stage.rglob("*.c"):
            c.unlink()
        manifest = {
            "source_root": str(sources.resolve()),
            "python": sys.version.split()[0],
            "modules": list(MODULES),
            "files": files,
        }
        (stage / MANIFEST).write_text(json.dumps(manifest, indent=1))
        if out.exists():
            shutil.rmtree(out)
        stage.chmod(0o755)
        stage.rename(out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out


def check_imports(tree: Path, modules: Sequence[str] = MODULES) -> None:
    """Import ``modules`` from ``tree`` in a child process (:func:`build` does, before it
    installs a tree): mypyc builds some code that only fails at import (a dataclass field
    annotated with the builtin ``slice`` raises ``KeyError: 'slice'``)."""
    code = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)"
    env = env_for(tree)
    proc = subprocess.run(
        [sys.executable, "-c", code, *modules],
        cwd=tree, env=env, capture_output=True, text=True,
    )  # fmt: skip
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-12:])
        raise CompiledBuildError(
            "the compiled tree was built, but a compiled module fails to import (a mypyc "
            f"limitation; fix the source or drop the module from MODULES):\n{tail}"
        )


def env_for(tree: Path | None) -> dict[str, str]:
    """The environment of a child process that runs ``tree`` (None: the pure sources). The
    working directory is kept off the child's path (``PYTHONSAFEPATH``, Python ≥ 3.11): a
    ``python -m`` child started in the source tree would import the sources first."""
    env = dict(os.environ)
    env["PYTHONSAFEPATH"] = "1"
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    paths = [p for p in paths if not (Path(p) / MANIFEST).exists()]
    if tree is not None:
        paths.insert(0, str(tree))
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env
