"""The workflow's config files, read as data: nothing in them is ever evaluated.

Snakemake's ``configfile:`` directive (and its own ``--configfile`` option) loads a file through
yte, which evaluates the Python expressions of a file that sets ``__use_yte__: true``. The
Snakefile therefore reads ``config/config.yaml``, every ``--configfile`` and every file named by
``--config configfiles=...`` itself, with :func:`yaml.safe_load` (:func:`read_config_file`), and
hands Snakemake the merged result (:func:`workflow_config`), with the precedence Snakemake gives
them: the workflow's file, then ``--configfile`` files, then ``configfiles`` files, then
``--config`` values.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import yaml

from waistmodel.errors import InputError
from waistmodel.settings import yaml_problem

__all__ = ["EXTRA_CONFIG_KEY", "merge_config", "read_config_file", "workflow_config"]

EXTRA_CONFIG_KEY = "configfiles"
"""The ``--config`` key naming more config files (``--config configfiles=lab.yaml``); read like
the workflow's own file, never through Snakemake's loader."""

_YTE_KEY = "__use_yte__"


def _text(path: str) -> str:
    """The file's text; one line naming the file (and the line) when it is absent or not UTF-8."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: config file not found; check the path") from None
    except OSError as exc:
        raise InputError(f"{path}: config file cannot be read ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(
            f"{path}: line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 text; save the "
            "file as UTF-8 (a text editor's 'UTF-8' encoding)"
        ) from None


def read_config_file(path: str | os.PathLike, read_by_snakemake: bool = False) -> dict[str, Any]:
    """Read one config file with :func:`yaml.safe_load` (no tag constructs an object, no
    template is evaluated); return its mapping (``{}`` for an empty file).

    Raises :class:`InputError` (one line naming the file) for a file that is absent, not UTF-8,
    not valid YAML (with its line and column), not a mapping, or that asks for yte templating
    (``__use_yte__``): a config file is data. ``read_by_snakemake``: the file came with
    Snakemake's ``--configfile``, which Snakemake loads itself before the workflow starts; the
    message then says how to give it as data.
    """
    path = str(path)
    text = _text(path)
    if problem := yaml_problem(path):
        raise InputError(problem)
    loaded = yaml.safe_load(text) or {}
    if _YTE_KEY in loaded:
        raise InputError(
            f"{path}: {_YTE_KEY}: config files are data and are never evaluated as templates; "
            f"remove the {_YTE_KEY} key and write the values themselves"
            + (
                f" (Snakemake reads a --configfile itself, templates included, before this "
                f"workflow starts: give it as --config {EXTRA_CONFIG_KEY}={path}, or make run "
                f"CONFIGFILE={path}, which this workflow reads as data only)"
                if read_by_snakemake
                else ""
            )
        )
    return loaded


def merge_config(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated with ``update`` in place, mapping by mapping (a section given in
    ``update`` keeps the keys of ``base`` it does not name, as Snakemake merges config); returns
    ``base``."""
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            merge_config(base[key], value)
        else:
            base[key] = value
    return base


def _extra_files(overrides: dict[str, Any]) -> list[str]:
    """The files ``--config configfiles=...`` names (one path, or a list)."""
    named = overrides.pop(EXTRA_CONFIG_KEY, None)
    if named is None or named == "":
        return []
    files = [named] if isinstance(named, str) else named
    if not isinstance(files, list) or not all(isinstance(f, str) and f for f in files):
        raise InputError(
            f"--config: {EXTRA_CONFIG_KEY}: {named!r} is not a path or a list of paths; use "
            f"{EXTRA_CONFIG_KEY}=config/lab.yaml or {EXTRA_CONFIG_KEY}='[a.yaml, b.yaml]'"
        )
    return files


def workflow_config(
    main_file: str, configfiles: list[str | os.PathLike], overrides: dict[str, Any]
) -> tuple[dict[str, Any], list[tuple[str, dict[str, Any]]]]:
    """The run's config and where each part came from.

    ``main_file``: the workflow's config file; ``configfiles``: Snakemake's ``--configfile``
    files; ``overrides``: the ``--config`` values (its ``configfiles`` key names more files).
    Returns the merged config and the sources as ``(label, values)`` from the lowest precedence
    to the highest (for :func:`waistmodel.settings.config_source`). Raises :class:`InputError`
    for the first file that cannot be read as data.
    """
    overrides = dict(overrides)
    cli_files = [os.path.relpath(f) for f in configfiles]
    sources = [(main_file, read_config_file(main_file))]
    sources += [(path, read_config_file(path, read_by_snakemake=True)) for path in cli_files]
    sources += [(path, read_config_file(path)) for path in _extra_files(overrides)]
    sources.append(("--config", overrides))
    config: dict[str, Any] = {}
    for _, values in sources:
        merge_config(config, copy.deepcopy(values))
    return config, sources
