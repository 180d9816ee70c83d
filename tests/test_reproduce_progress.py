"""``netsim reproduce`` shows progress (issue #27 item 7): a line when each step starts and ends with its
wall time, a line when each command starts and ends with its wall time, and the command's own progress
bar between them (stderr); with ``quiet`` the commands run with --quiet and draw no bar."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from netsim.studies import reproduce
from netsim.studies.reproduce.steps import STEP_FILE

SCENARIO = Path(__file__).parents[1] / "scenarios" / "quickstart.yaml"
TINY_RUN = ["--protocols", "ideal,fp", "--set", "deployment.n_subnets=2", "--workers", "1"]


@pytest.mark.parametrize("quiet", [False, True])
def test_every_step_and_command_shows_its_progress_and_wall_time(tmp_path, capsys, monkeypatch, quiet):
    repro = reproduce.Reproduction(tmp_path / "r", reproduce.TINY, scenarios=SCENARIO.parent, quiet=quiet)

    def step() -> None:
        repro.run("runs", str(SCENARIO), tmp_path / "r" / "runs" / "tiny", 2, *TINY_RUN, frames=5)

    monkeypatch.setattr(repro, "build_steps", lambda: [reproduce.Step("runs", "A tiny run", step)])
    monkeypatch.setattr(reproduce.Reproduction, "check_inputs", lambda self: None)
    capsys.readouterr()
    repro.execute()
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0] == "[1/1] runs: A tiny run"
    assert lines[1].strip().startswith("netsim run scenarios/quickstart.yaml --out DIR/runs/tiny")
    assert ("--quiet" in lines[1]) == quiet
    assert re.fullmatch(r"\s+finished in \d+\.\d s", lines[2]), lines[2]
    assert re.fullmatch(r"\s+done in \d+\.\d s", lines[3]), lines[3]
    assert (tmp_path / "r" / "runs" / STEP_FILE).exists()
    if quiet:
        assert err == ""
    else:  # the runner's tqdm bar over the episodes
        assert "quickstart" in err and "2/2" in err and "ep" in err, err
