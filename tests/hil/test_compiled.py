"""The compiled build (:mod:`hil.compiled`): freshness, environments, and the same traces.

The last test builds the real tree with mypyc (or reuses a fresh ``build/compiled``) and runs
the single joint and the standing COMAN in both builds, in child processes: the traces must be
identical and the compiled children must have imported every compiled module."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hil.compiled as hc
from hil.bench_builds import compare_builds, compare_controller, compiled_tree
from hil.compiled_checks import class_keywords, interpreted_subclasses
from hil.config import CONFIG_DIR


def _fake_sources(root: Path) -> Path:
    for pkg in hc.PACKAGES:
        (root / pkg).mkdir(parents=True)
        (root / pkg / "__init__.py").write_text(f"# {pkg}\n")
    (root / "bus" / "codec.py").write_text("X = 1\n")
    (root / "bus" / "protocol.dbc").write_text('VERSION ""\n')
    return root


def _fake_tree(tree: Path, sources: Path) -> Path:
    tree.mkdir()
    manifest = {"source_root": str(sources), "files": hc._source_files(sources)}
    (tree / hc.MANIFEST).write_text(json.dumps(manifest))
    return tree


def test_a_tree_built_from_the_sources_here_is_fresh(tmp_path: Path) -> None:
    src = _fake_sources(tmp_path / "src")
    hc.check_fresh(_fake_tree(tmp_path / "tree", src))  # no error
    assert "bus/protocol.dbc" in hc._source_files(src)  # data files count too


@pytest.mark.parametrize("change", ["edit", "delete", "add", "edit_data"])
def test_a_tree_older_than_its_sources_is_refused_with_the_changed_file(
    tmp_path: Path, change: str
) -> None:
    src = _fake_sources(tmp_path / "src")
    tree = _fake_tree(tmp_path / "tree", src)
    target = {
        "edit": ("bus/codec.py", "X = 2\n"),
        "delete": ("bus/codec.py", None),
        "add": ("plant/new.py", "Y = 1\n"),
        "edit_data": ("bus/protocol.dbc", 'VERSION "2"\n'),
    }[change]
    path = src / target[0]
    if target[1] is None:
        path.unlink()
    else:
        path.write_text(target[1])
    with pytest.raises(hc.StaleCompiledBuildError, match=target[0].replace(".", r"\.")) as e:
        hc.check_fresh(tree)
    assert "make fast" in str(e.value)


def test_build_products_and_caches_are_not_sources(tmp_path: Path) -> None:
    src = _fake_sources(tmp_path / "src")
    before = hc._source_files(src)
    (src / "bus" / "codec.cpython-311-x86_64-linux-gnu.so").write_bytes(b"\0")
    (src / "bus" / "__pycache__").mkdir()
    (src / "bus" / "__pycache__" / "codec.cpython-311.pyc").write_bytes(b"\0")
    assert hc._source_files(src) == before


def test_no_compiled_module_declares_a_class_with_keywords() -> None:
    for m in hc.MODULES:  # mypyc would drop msgspec's frozen=True / tag=True
        path = hc.SOURCE_ROOT / (m.replace(".", "/") + ".py")
        assert class_keywords(path.read_text(), m) == []


def test_no_interpreted_class_inherits_from_a_compiled_one() -> None:
    tests = hc.SOURCE_ROOT / "tests"
    assert interpreted_subclasses(hc.SOURCE_ROOT, hc.MODULES, hc.PACKAGES, (tests,)) == []


def test_interpreted_subclasses_of_compiled_classes_are_found(tmp_path: Path) -> None:
    root = tmp_path / "src"
    for m in hc.MODULES:  # the compiled modules' class names, from the real sources
        dst = root / (m.replace(".", "/") + ".py")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(hc.SOURCE_ROOT / (m.replace(".", "/") + ".py"), dst)
    extra = tmp_path / "tests"
    extra.mkdir()
    (extra / "test_x.py").write_text(
        "from bus.can_endpoint import CanEndpoint\n"
        "from boards.torque_laws import TorqueLaw as Law\n"
        "class Mine(CanEndpoint):\n    pass\n"
        "class Other(Law):\n    pass\n"
        "class Fine(object):\n    pass\n"
    )
    found = interpreted_subclasses(root, hc.MODULES, hc.PACKAGES, (extra,))
    assert [f.split(" ", 1)[1] for f in found] == [
        "Mine(CanEndpoint from bus.can_endpoint)",
        "Other(Law from boards.torque_laws)",
    ]


def test_class_keywords_are_found() -> None:
    src = "class A(msgspec.Struct, frozen=True, tag=True):\n    x: int\nclass B:\n    pass\n"
    assert class_keywords(src, "m") == ["m:1 A(frozen=…, tag=…)"]


def test_a_plain_folder_is_not_a_compiled_tree(tmp_path: Path) -> None:
    hc.check_fresh(tmp_path)  # no manifest: nothing to check
    tree, why = compiled_tree(tmp_path / "none")
    assert tree is None and "no compiled tree" in why


def test_child_environments_put_exactly_one_tree_first(tmp_path: Path, monkeypatch) -> None:
    old = _fake_tree(tmp_path / "old", _fake_sources(tmp_path / "src"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(old), "/somewhere"]))
    assert hc.env_for(None)["PYTHONPATH"] == "/somewhere"
    new = tmp_path / "new"
    assert hc.env_for(new)["PYTHONPATH"] == os.pathsep.join([str(new), "/somewhere"])


def test_without_a_compiler_the_build_says_why(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(shutil, "which", lambda _: None)  # the machine's compiler: an edge
    ok, why = hc.compiler_status()
    assert not ok and "no C compiler" in why
    with pytest.raises(hc.CompiledBuildError, match="no C compiler"):
        hc.build(tmp_path / "tree")
    assert not (tmp_path / "tree").exists()


def test_a_module_that_fails_to_import_stops_the_build(tmp_path: Path) -> None:
    """The import check a build runs before installing its tree (mypyc compiles some code
    that only fails at import: a dataclass field annotated ``slice``)."""
    (tmp_path / "pkgx").mkdir()
    (tmp_path / "pkgx" / "__init__.py").write_text("")
    (tmp_path / "pkgx" / "fine.py").write_text("X = 1\n")
    (tmp_path / "pkgx" / "broken.py").write_text("raise KeyError('slice')\n")
    hc.check_imports(tmp_path, ("pkgx.fine",))
    with pytest.raises(hc.CompiledBuildError, match="fails to import") as e:
        hc.check_imports(tmp_path, ("pkgx.fine", "pkgx.broken"))
    assert "KeyError: 'slice'" in str(e.value)


def test_this_interpreter_reports_the_build_it_imported() -> None:
    s = hc.status()
    for name in hc.MODULES:
        mod = __import__(name, fromlist=["_"])
        assert (name in s.compiled_modules) == (not str(mod.__file__).endswith(".py"))
    assert (s.tree is not None) == s.compiled


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ok, why = hc.compiler_status()
    if not ok:
        pytest.skip(f"cannot build the compiled tree here: {why}")
    fresh, _ = compiled_tree(hc.DEFAULT_OUT)
    return fresh or hc.build(tmp_path_factory.mktemp("compiled") / "tree")


@pytest.mark.slow
def test_the_compiled_tree_runs_both_robots_with_the_same_traces(tree: Path) -> None:
    manifest = json.loads((tree / hc.MANIFEST).read_text())
    assert manifest["modules"] == list(hc.MODULES)
    assert (tree / "configs").resolve() == (hc.SOURCE_ROOT / "configs").resolve()
    figures = compare_builds(
        {
            "single_joint": (CONFIG_DIR / "single_joint.yaml", 0.3),
            "whole_body": (CONFIG_DIR / "scenarios" / "stance.yaml", 0.1),
        },
        repeats=1,
        tree=tree,
    )
    assert figures["compiled_tree"] == str(tree)
    for kind in ("single_joint", "whole_body"):
        fig = figures[kind]
        assert fig["traces_identical"], kind
        assert fig["pure"]["compiled_modules"] == 0
        assert fig["compiled"]["compiled_modules"] == len(hc.MODULES)
        assert fig["ratio_compiled_to_pure"] > 0
    ctl = compare_controller(CONFIG_DIR / "scenarios" / "stance.yaml", 30, repeats=1, tree=tree)
    assert ctl["pure"]["compiled_modules"] == 0
    assert ctl["compiled"]["compiled_modules"] == len(hc.MODULES)
    for b in ("pure", "compiled"):
        assert ctl[b]["wbc_failures"] == 0 and ctl[b]["estimator_staged"]["median_ms"] > 0


def _tree_copy(tmp_path: Path) -> Path:
    """A tree as :func:`hil.compiled.build` lays it out, without compiling (pure modules)."""
    tree = tmp_path / "tree"
    for pkg in hc.PACKAGES:
        shutil.copytree(
            hc.SOURCE_ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__")
        )
    (tree / "configs").symlink_to(hc.SOURCE_ROOT / "configs", target_is_directory=True)
    files = hc._source_files(tree)
    manifest = {"source_root": str(hc.SOURCE_ROOT), "modules": [], "files": files}
    (tree / hc.MANIFEST).write_text(json.dumps(manifest))
    return tree


def _hil(tree: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "hil.cli", *args]
    return subprocess.run(cmd, env=hc.env_for(tree), capture_output=True, text=True, cwd=tree)


@pytest.mark.parametrize("stale", [False, True])
def test_hil_refuses_to_start_from_a_stale_tree(tmp_path: Path, stale: bool) -> None:
    tree = _tree_copy(tmp_path)
    if stale:  # the tree says it was built from a codec.py that is not the one here
        manifest = json.loads((tree / hc.MANIFEST).read_text())
        manifest["files"]["bus/codec.py"] = "0" * 64
        (tree / hc.MANIFEST).write_text(json.dumps(manifest))
    proc = _hil(tree, "bench", "--repeats", "0", "--out", str(tmp_path / "bench"))
    if stale:
        assert proc.returncode == 2
        assert "older sources (bus/codec.py changed" in proc.stdout + proc.stderr
    else:  # fresh: hil starts and bench refuses its argument itself
        assert "older sources" not in proc.stdout + proc.stderr
        assert proc.returncode == 2 and "greater than or equal to 1" in proc.stdout + proc.stderr
