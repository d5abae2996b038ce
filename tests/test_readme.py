"""README.md leads with the two commands; CI runs exactly the test command."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S)
    assert block, "README.md must open with a ```bash block"
    assert text.index("```bash") < 1200, "the commands must lead the README"
    return [ln for ln in block.group(1).splitlines() if ln.strip() and not ln.startswith("#")]


def test_two_commands_and_ci_runs_the_test_command():
    main_job, tests = _commands()
    assert re.search(r'pip install -e "?\.', main_job) and "pytest" in tests
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert tests in ci, ".ci/run must run the README's test command verbatim"


def test_main_job_files_exist():
    main_job, _ = _commands()
    for word in shlex.split(main_job):
        if word.startswith(("sample_data/", "pipelines/")):
            assert (REPO / word).is_file(), f"{word} named in the README is missing"
