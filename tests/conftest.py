"""Suite-wide: never test a compiled tree built from older sources (``make unit FAST=1``)."""

from __future__ import annotations

import pytest

from hil.compiled import check_fresh, on_path_but_unused, status


def pytest_configure(config: pytest.Config) -> None:
    check_fresh()  # raises StaleCompiledBuildError naming the changed files
    tree = on_path_but_unused()
    if tree is not None:
        pytest.exit(
            f"PYTHONPATH names the compiled tree {tree} but the sources were imported "
            "(the working directory came first): run with PYTHONSAFEPATH=1 (`make unit FAST=1`)",
            returncode=4,
        )


def pytest_report_header(config: pytest.Config) -> str:
    s = status()
    if not s.compiled:
        return "humanoid-hil build: pure Python"
    return f"humanoid-hil build: compiled tree {s.tree} ({len(s.compiled_modules)} modules)"
