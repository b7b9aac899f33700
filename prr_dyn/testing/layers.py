"""The layers of prr-dyn, checked by import-linter.

The contract is the ``layers`` contract of ``pyproject.toml``
(``[tool.importlinter]``; docs/architecture.md, "Layout", says what the
layers are). Check it with

    python -m prr_dyn.testing.layers          # exit 0: kept, 1: broken

(``tests/test_layers.py`` runs the same check). Plain ``lint-imports`` does
not see the whole package: ``control/`` is installed as ``prr_dyn.control``
(setup.py's ``package_dir``), and import-linter's graph builder (grimp)
looks for sub-packages only inside the folder of ``prr_dyn``, so in an
editable install it reports the ``control`` layer missing. :func:`lint`
runs import-linter with a graph builder that also reads the folders that
setup.py maps into ``prr_dyn`` (:data:`MAPPED`), as installed; ``folders``
(``--folder NAME=PATH``) checks another copy of the sources instead, e.g.
one with an injected breach.

grimp reads every import statement of a module, at module level, inside a
function or under ``if TYPE_CHECKING:``, so a function-level import that
reaches a higher layer breaks the contract like any other.

Written against import-linter 2.18 and grimp 3.21 (the ``test`` extra asks
for import-linter >= 2.18): the graph builder and the package finder are
theirs to replace (``settings.GRAPH_BUILDER``, grimp's ``PACKAGE_FINDER``),
and the contract uses ``ignored_imports``, the name 2.18 reads.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from typing import Any

import grimp
from grimp.adaptors.packagefinder import ImportLibPackageFinder
from grimp.application.config import settings as grimp_settings
from importlinter import configuration
from importlinter.application import use_cases
from importlinter.application.app_config import settings

__all__ = ["ROOT", "MAPPED", "PYPROJECT", "installed_folders", "lint", "main"]

#: The package the contract is about.
ROOT = "prr_dyn"

#: Its sub-packages installed from folders of their own (setup.py's ``ROOTS``).
MAPPED = ("prr_dyn.control", "prr_dyn.urdf")

#: The configuration holding the contract.
PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def installed_folders() -> dict[str, Path]:
    """Package name → folder, as installed: :data:`ROOT`'s, and each of
    :data:`MAPPED` that is not inside it (an editable install; in a wheel
    they are sub-folders of ``prr_dyn/``, found as such)."""
    def folder(name: str) -> Path:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            raise ModuleNotFoundError(f"package {name} is not installed")
        return Path(list(spec.submodule_search_locations)[0]).resolve()

    root = folder(ROOT)
    out = {ROOT: root}
    for name in MAPPED:
        sub = folder(name)
        if root not in sub.parents:
            out[name] = sub
    return out


class _FolderFinder(ImportLibPackageFinder):
    """grimp's package finder, with given folders for given package names
    (a sub-package among them is taken as a root of its own)."""

    def __init__(self, folders: dict[str, Path]) -> None:
        self.folders = folders

    def determine_package_directories(self, package_name: str, file_system: Any) -> set[str]:
        if package_name in self.folders:
            return {str(self.folders[package_name])}
        return super().determine_package_directories(package_name, file_system)


class _GraphBuilder:
    """import-linter's graph builder, building the graph of the root
    packages and of their sub-packages in ``folders``."""

    def __init__(self, folders: dict[str, Path]) -> None:
        self.folders = folders

    def build(self, root_package_names: list[str], cache_dir: str | None,
              include_external_packages: bool = False,
              exclude_type_checking_imports: bool = False) -> grimp.ImportGraph:
        extra = [name for name in self.folders if name not in root_package_names
                 and any(name.startswith(f"{root}.") for root in root_package_names)]
        saved = grimp_settings.PACKAGE_FINDER
        grimp_settings.configure(PACKAGE_FINDER=_FolderFinder(self.folders))
        try:
            return grimp.build_graph(*root_package_names, *extra,
                                     include_external_packages=include_external_packages,
                                     exclude_type_checking_imports=exclude_type_checking_imports,
                                     cache_dir=None)
        finally:
            grimp_settings.configure(PACKAGE_FINDER=saved)


def lint(config: str | Path = PYPROJECT, folders: dict[str, Path] | None = None) -> bool:
    """Check the contracts of ``config`` (default prr-dyn's pyproject.toml)
    on the sources in ``folders`` (default :func:`installed_folders`),
    printing import-linter's report; True if every contract is kept."""
    configuration.configure()
    settings.configure(GRAPH_BUILDER=_GraphBuilder(folders or installed_folders()))
    return use_cases.lint_imports(config_filename=str(config), cache_dir=None,
                                  no_logo=True) == use_cases.SUCCESS


def main(argv: list[str] | None = None) -> int:
    """``python -m prr_dyn.testing.layers [--config FILE] [--folder NAME=PATH ...]``."""
    parser = argparse.ArgumentParser(prog="python -m prr_dyn.testing.layers",
                                     description="check prr-dyn's layers contract (import-linter)")
    parser.add_argument("--config", default=str(PYPROJECT), help="file with the contract (pyproject.toml)")
    parser.add_argument("--folder", action="append", default=[], metavar="NAME=PATH",
                        help="read package NAME from PATH (repeatable; default: as installed)")
    args = parser.parse_args(argv)
    folders = None
    if args.folder:
        folders = {}
        for item in args.folder:
            name, sep, path = item.partition("=")
            if not sep:
                parser.error(f"--folder {item!r}: expected NAME=PATH")
            folders[name] = Path(path).resolve()
    return 0 if lint(args.config, folders) else 1


if __name__ == "__main__":
    sys.exit(main())
