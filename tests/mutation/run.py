"""make mutate: mutation testing of the core numerical modules with mutmut.

mutmut imports the mutated package from ``src/``, so the run happens in a staging copy of the
repository (``build/mutation``: every file git knows, with the package moved to
``src/waistmodel`` and ``workflow/src`` pointing there); pyproject's ``[tool.mutmut]`` names the
modules and the fast tests. The whole set is about 11,000 mutants (hours on two cores), so by
default a reproducible random sample of ``MUTATE_SAMPLE`` (400) is run, which gives the score
to about ±2.5 %; ``MUTATE_SAMPLE=0`` runs them all. Prints every surviving mutant and the score,
killed / (killed + survived), for docs/development.md.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STAGE = ROOT / "build" / "mutation"
MUTMUT = Path(sys.executable).with_name("mutmut")
SEED = 2023


def stage() -> None:
    """Every file git knows (tracked or new, not ignored), with the package at src/waistmodel."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, capture_output=True, check=True,
    ).stdout.decode().split("\0")  # fmt: skip
    shutil.rmtree(STAGE, ignore_errors=True)
    package = Path("workflow", "src")
    for name in filter(None, listed):
        source, relative = ROOT / name, Path(name)
        if relative.is_relative_to(package):
            relative = Path("src") / relative.relative_to(package)
        (STAGE / relative).parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():  # config/paper, workflow/schemas: links into the package
            (STAGE / relative).symlink_to(os.readlink(source))
        elif source.is_file():
            shutil.copy2(source, STAGE / relative)
    (STAGE / "workflow" / "src").symlink_to(Path("..") / "src")


def mutmut(*args: str) -> str:
    """Run mutmut in the staging copy; its output."""
    env = dict(os.environ, PYTHONPATH="")
    done = subprocess.run(
        [str(MUTMUT), *args], cwd=STAGE, env=env, capture_output=True, text=True, check=False
    )
    return done.stdout


def statuses() -> dict[str, str]:
    """{mutant: status} of every mutant mutmut knows."""
    found = re.findall(r"^\s*(\S+__mutmut_\d+): (.+)$", mutmut("results", "--all", "true"), re.M)
    return dict(found)


def main() -> int:
    stage()
    jobs = os.environ.get("MUTATE_JOBS", "2")
    mutmut("run", "--max-children", jobs, "no-such-mutant")  # generate and collect the stats
    names = sorted(statuses())
    size = int(os.environ.get("MUTATE_SAMPLE", "400"))
    chosen = sorted(random.Random(SEED).sample(names, size)) if 0 < size < len(names) else names
    print(f"{len(names)} mutants; running {len(chosen)}", flush=True)
    for start in range(0, len(chosen), 200):
        mutmut("run", "--max-children", jobs, *chosen[start : start + 200])
    result = statuses()
    outcome = {name: result[name] for name in chosen}
    survived = sorted(name for name, status in outcome.items() if status == "survived")
    killed = sum(status == "killed" for status in outcome.values())
    others = len(chosen) - killed - len(survived)
    for name in survived:
        print(f"survived: {name}")
    score = killed / max(1, killed + len(survived))
    print(
        f"mutation score: {killed} killed of {killed + len(survived)} = {score:.1%} "
        f"({others} neither killed nor survived: no covering test, timeout or skipped)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
