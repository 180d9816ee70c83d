"""The commands of examples/rl/README.md run as written (issue #27 item 9): every line of its ``sh``
blocks (continuations joined), from the repository's root, ``.venv/bin/`` standing for this Python's
environment; the overrides are ``--out`` into a temporary directory for ``netsim run`` (which
otherwise writes runs/quickstart/ in the repository) and ``--no-figures`` (the figures of a run are
tested by tests/test_run_figures.py; here they would take most of the command's time)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
README = ROOT / "examples" / "rl" / "README.md"


def readme_commands() -> list[list[str]]:
    """The commands of the README's ``sh`` blocks, each split as the shell would."""
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    text = "\n".join(blocks).replace("\\\n", " ")
    return [shlex.split(line, comments=True) for line in text.splitlines() if line.strip()]


def test_the_readme_has_the_commands_it_describes():
    cmds = readme_commands()
    assert [c[0] for c in cmds] == [".venv/bin/python", ".venv/bin/python", ".venv/bin/netsim", ".venv/bin/python"] + [
        ".venv/bin/netsim"
    ]
    scripts = ["examples/rl/random_agent.py", "examples/rl/scripted_agent.py", "run", "examples/rl/reward_scales.py"]
    assert [c[1] for c in cmds] == [*scripts, "run"]


@pytest.mark.parametrize("index", range(5))
def test_a_readme_command_runs_as_written(index, tmp_path):
    argv = readme_commands()[index]
    tool = Path(sys.executable).with_name(Path(argv[0]).name)  # .venv/bin/python or .venv/bin/netsim
    assert tool.exists(), tool
    extra = ["--out", str(tmp_path / "run"), "--no-figures"] if argv[1] == "run" else []
    proc = subprocess.run([str(tool), *argv[1:], *extra], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    if argv[1] == "run":
        assert (tmp_path / "run" / "plants.parquet").is_file()
        assert ("scripted_rl" if index == 2 else "ippo") in proc.stdout
    else:
        assert proc.stdout.strip(), proc.stderr
