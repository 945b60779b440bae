"""Config files are data: nothing in config/config.yaml, a --configfile or a file of
``--config configfiles=`` is evaluated; an undecodable file is one line; the ``section.key=value``
notation of the messages works in ``make run CONFIG=``.

The workflow tests dry-run the real Snakefile in a copy of the repository on one synthetic subject.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from waistmodel.demo import synth
from waistmodel.errors import InputError
from waistmodel.settings import normalise_config
from waistmodel.workflow_config import read_config_file, workflow_config

REPO = Path(__file__).resolve().parents[1]
TIMEOUT_S = 300


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("configfiles")
    shutil.copy2(REPO / "Snakefile", root / "Snakefile")
    shutil.copy2(REPO / "Makefile", root / "Makefile")
    shutil.copy2(REPO / "pyproject.toml", root / "pyproject.toml")
    os.utime(root / "pyproject.toml", (0, 0))  # never newer than the shared venv's stamp
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for folder in ("workflow", "config"):
        shutil.copytree(REPO / folder, root / folder, ignore=ignore)
    (root / ".venv").symlink_to(Path(sys.executable).parents[1])  # the venv running the tests
    synth.write_demo_cohort(root / "raw" / "demo", n_subjects=1, seed=2023)
    (root / "config/subjects.tsv").write_text("subject\traw\nS01\traw/demo/S01.c3d\n")
    return root


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO / "workflow" / "src")}


def _dry_run(root: Path, *args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "snakemake", "--profile", "workflow/profiles/local", "-n"]
    return subprocess.run(
        [*command, *args], cwd=root, env=_env(), capture_output=True, text=True, timeout=TIMEOUT_S
    )


def _ours(done: subprocess.CompletedProcess) -> list[str]:
    """stderr without Snakemake's own line naming the profile."""
    return [line for line in done.stderr.splitlines() if not line.startswith("Using profile")]


def _yte_file(path: Path, where: Path = Path("/tmp")) -> Path:
    """A config file whose yte template would create a file in ``where`` when evaluated; returns
    that file."""
    target = where / f"pwned-{uuid.uuid4().hex}"
    path.write_text(
        "__use_yte__: true\n"
        f"cohort: ?f\"{{open('{target}', 'w').write('evaluated')}}config/subjects.tsv\"\n",
        encoding="utf-8",
    )
    return target


def test_a_yte_template_in_the_workflow_s_config_is_never_evaluated(repo):
    config = repo / "config/config.yaml"
    good = config.read_text(encoding="utf-8")
    try:
        target = _yte_file(config)
        done = _dry_run(repo)
        assert not target.exists()
        assert done.returncode == 2
        assert _ours(done) == [
            "config/config.yaml: __use_yte__: config files are data and are never evaluated as "
            "templates; remove the __use_yte__ key and write the values themselves"
        ]
    finally:
        config.write_text(good, encoding="utf-8")
    assert _dry_run(repo).returncode == 0


def test_more_config_files_are_read_as_data_from_config_and_make(repo):
    target = _yte_file(repo / "lab.yaml")
    done = _dry_run(repo, "--config", "configfiles=lab.yaml")
    assert not target.exists() and done.returncode == 2
    assert len(_ours(done)) == 1 and _ours(done)[0].startswith("lab.yaml: __use_yte__: ")

    made = subprocess.run(
        ["make", "run", "CONFIGFILE=lab.yaml", "COHORT=config/subjects.tsv"],
        cwd=repo, env={**_env(), "PATH": "/usr/bin:/bin"}, capture_output=True, text=True,
        timeout=TIMEOUT_S,
    )  # fmt: skip
    assert not target.exists() and made.returncode != 0
    assert any(line.startswith("lab.yaml: __use_yte__: ") for line in made.stderr.splitlines())
    assert "Traceback" not in made.stderr

    (repo / "lab.yaml").write_text("model:\n  r2_min: 1.5\n", encoding="utf-8")
    done = _dry_run(repo, "--config", "configfiles=lab.yaml")
    assert _ours(done) == ["lab.yaml: model.r2_min: 1.5 is not allowed; use a number >= 0 and <= 1"]
    # --config values win over the files, as in Snakemake
    done = _dry_run(repo, "--config", "configfiles=lab.yaml", "model={r2_min: 0.99}")
    assert done.returncode == 0, done.stderr[-2000:]


def test_a_yte_template_in_a_snakemake_configfile_stops_the_run(repo):
    # Snakemake loads a --configfile itself before any line of the workflow runs (so a template
    # in it has been evaluated by then): the workflow refuses it and says how to give it as data
    target = _yte_file(repo / "given.yaml", where=repo)  # no litter in /tmp: Snakemake runs it
    done = _dry_run(repo, "--configfile", "given.yaml")
    target.unlink(missing_ok=True)
    assert done.returncode == 2
    lines = _ours(done)
    assert len(lines) == 1 and lines[0].startswith("given.yaml: __use_yte__: ")
    assert "--config configfiles=given.yaml" in lines[0] and "Traceback" not in done.stderr


def test_invalid_utf8_in_the_config_is_one_line_naming_the_file_and_line(repo):
    config = repo / "config/config.yaml"
    good = config.read_bytes()
    try:
        config.write_bytes(good.replace(b"model:", b"# caf\xe9\nmodel:", 1))
        done = _dry_run(repo)
        line = good[: good.index(b"model:")].count(b"\n") + 1
        assert done.returncode == 2
        assert _ours(done) == [
            f"config/config.yaml: line {line}: byte 0xe9 is not UTF-8 text; save the file as "
            "UTF-8 (a text editor's 'UTF-8' encoding)"
        ]
    finally:
        config.write_bytes(good)


def _make_command(repo: Path, config: str) -> list[str]:
    """The snakemake command ``make run`` would run with ``CONFIG=config``."""
    shown = subprocess.run(
        ["make", "-n", "run", "COHORT=config/subjects.tsv", f"CONFIG={config}"],
        cwd=repo, env=_env(), capture_output=True, text=True, timeout=TIMEOUT_S, check=True,
    )  # fmt: skip
    line = next(x for x in shown.stdout.splitlines() if "snakemake" in x and "--config" in x)
    words = shlex.split(line.split("||")[0])
    return words[words.index("--config") :]


def test_make_config_takes_the_notation_of_the_messages(repo):
    args = _make_command(repo, "model.r2_min=0.99 plan.kt=2")
    expected = ["cohort=config/subjects.tsv", "model={r2_min: 0.99}", "plan={kt: 2}"]
    assert args == ["--config", *expected]
    assert _dry_run(repo, *args).returncode == 0

    out_of_range = _dry_run(repo, *_make_command(repo, "model.r2_min=1.5"))
    assert _ours(out_of_range) == [
        "--config: model.r2_min: 1.5 is not allowed; use a number >= 0 and <= 1"
    ]
    bare = _dry_run(repo, *_make_command(repo, "r2_min=0.99"))
    assert bare.returncode == 2
    assert len(_ours(bare)) == 1
    assert _ours(bare)[0].startswith("r2_min is in section model: use CONFIG='model.r2_min=0.99'")

    nonsense = subprocess.run(
        ["make", "-n", "run", "CONFIG=nonsense"], cwd=repo, env=_env(), capture_output=True,
        text=True, timeout=TIMEOUT_S,
    )  # fmt: skip
    assert nonsense.returncode != 0
    expected = "CONFIG='nonsense' is not key=value; use e.g. CONFIG='model.r2_min=0.99'"
    assert expected in nonsense.stderr


def test_config_files_merge_with_snakemake_s_precedence(tmp_path):
    main = tmp_path / "main.yaml"
    main.write_text("model:\n  r2_min: 0.9\n  drift_sigma: 3\nraw_root: raw\n")
    lab = tmp_path / "lab.yaml"
    lab.write_text("model:\n  r2_min: 0.95\n")
    config, sources = workflow_config(
        str(main), [], {"configfiles": str(lab), "model": {"r2_min": "0.99"}}
    )
    assert config == {"model": {"r2_min": "0.99", "drift_sigma": 3}, "raw_root": "raw"}
    assert [label for label, _ in sources] == [str(main), str(lab), "--config"]
    assert normalise_config(config)["model"]["r2_min"] == 0.99


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("a: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
        ("- a\n- b\n", "the config must be a YAML mapping"),
        ("__use_yte__: false\n", "__use_yte__: config files are data"),
    ],
)
def test_a_config_file_is_plain_data_or_one_line(tmp_path, text, problem):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=problem):
        read_config_file(path)


def test_a_dotted_key_in_a_file_moves_into_its_section():
    assert normalise_config({"model.r2_min": "0.99"}) == {"model": {"r2_min": 0.99}}
