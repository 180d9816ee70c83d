"""A generic resumable plan of steps in one directory: each step writes into its own subdirectory
and, once finished, a marker (``STEP_FILE``) there, so running the plan again skips the finished
steps and runs the others (an interrupted one resumes: the netsim commands it runs resume on the
same ``--out``). A step may run ``netsim`` commands in this process (:meth:`StepRunner.netsim`),
each skipped once it has succeeded. ``STATE_FILE`` is the plan's manifest (netsim/studies/): it
records the plan's identity, and another plan in the same directory is refused in one line.

Progress: a line when each step starts and when it ends (its wall time), a line when each command
starts and ends (its wall time), and between them the command's own progress bars and lines on
stderr, unless ``quiet`` (the commands then run with ``--quiet``).

A plan subclasses :class:`StepRunner` and gives :meth:`~StepRunner.build_steps`,
:meth:`~StepRunner.identity` and :meth:`~StepRunner.refusal` (the paper's plan:
:class:`netsim.studies.reproduce.plan.Reproduction`)."""

from __future__ import annotations

import contextlib
import json
import shlex
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from netsim import studies
from netsim.core import files
from netsim.core.errors import UserError

STEP_FILE = "reproduce-step.json"
PARTIAL_FILE = "reproduce-step.partial.json"
CMD_FILE = ".reproduce-cmd.json"
STATE_FILE = "reproduce.json"
LOG_FILE = "reproduce.log"


@dataclass
class Step:
    key: str  # subdirectory of DIR
    title: str
    fn: Callable[[], None]
    items: str = ""  # which paper items use it


def now() -> str:
    """The local time, ISO 8601 to the second (markers and reports)."""
    return datetime.now(UTC).astimezone().isoformat(timespec="seconds")


@dataclass
class StepRunner:
    """Runs the steps of a plan in ``out`` (see the module doc)."""

    out: Path
    say: Callable[[str], None] = field(default=print, kw_only=True)
    quiet: bool = field(default=False, kw_only=True)  # the commands' progress bars and lines off
    steps: list[Step] = field(default_factory=list, kw_only=True)
    _commands: dict = field(default_factory=dict, kw_only=True)

    IDENTITY_KEY = "plan"  # where STATE_FILE holds the identity

    # ---- what a plan gives ------------------------------------------------------------------
    def build_steps(self) -> list[Step]:
        """The steps, in order (also kept in ``self.steps``)."""
        return self.steps

    def identity(self) -> dict:
        """What must be equal for two invocations to continue the same plan in ``out``."""
        return {}

    def refusal(self, old: dict) -> str:
        """The one-line error when ``out`` holds another plan (``old``: its identity)."""
        return f"--out {self.out}: holds another plan; choose another --out"

    def step_info(self) -> dict:
        """Extra fields of every step marker."""
        return {}

    def check_inputs(self) -> None:
        """Raise UserError for bad input that can be seen before any step runs."""

    def shown(self, argv: list[str]) -> str:
        """A command as the logs and markers show it: DIR instead of the output directory."""
        return shlex.join(["netsim"] + [a.replace(str(self.out), "DIR") for a in argv])

    def quiet_flag(self) -> list[str]:
        """``["--quiet"]`` for the commands when the plan is quiet, else nothing (they show progress)."""
        return ["--quiet"] if self.quiet else []

    # ---- running ----------------------------------------------------------------------------
    def netsim(self, step: str, argv: list[str], out_dir: Path) -> None:
        """Run one netsim command in this process, its stdout into the step's log; skipped when its
        output directory holds the marker of an earlier successful run of it."""
        from netsim.cli import main

        out_dir = Path(out_dir)
        marker = out_dir / CMD_FILE
        self._commands.setdefault(step, []).append(self.shown(argv))
        if marker.exists():
            return
        step_dir = self.out / step
        step_dir.mkdir(parents=True, exist_ok=True)
        self.say(f"      {self.shown(argv)}")
        t0 = time.perf_counter()
        with open(step_dir / LOG_FILE, "a") as log, contextlib.redirect_stdout(log):
            print(f"$ {self.shown(argv)}", flush=True)
            rc = main(argv)
        self.say(f"      {'finished' if rc == 0 else f'exit {rc}'} in {time.perf_counter() - t0:.1f} s")
        if rc == 130:
            raise KeyboardInterrupt
        if rc != 0:
            raise UserError(f"step {step}: `{self.shown(argv)}` failed (exit {rc}); see {step_dir / LOG_FILE}")
        out_dir.mkdir(parents=True, exist_ok=True)
        files.atomic_write(marker, json.dumps({"argv": argv, "finished": now()}, indent=2))

    def manifest(self) -> studies.Manifest:
        """STATE_FILE: the plan's identity under :attr:`IDENTITY_KEY`, when it started, how often it ran."""
        return studies.Manifest(self.out / STATE_FILE, key=self.IDENTITY_KEY)

    def _record(self, old: dict | None) -> dict:
        """STATE_FILE's new record: this invocation counted."""
        if old is None:
            return {self.IDENTITY_KEY: self.identity(), "started": now(), "invocations": 1}
        return dict(old, invocations=old.get("invocations", 0) + 1)

    def execute(self) -> list[dict]:
        """Run every step not finished before; returns one status dict per step. ``out`` is owned
        (locked) throughout and refused if it holds another plan (netsim/studies/); a reproduction
        stopped before any result was kept leaves nothing it made."""
        refusal = lambda old, key: self.refusal(old)  # noqa: E731 - the plan's line, whatever differs
        with studies.open_study(
            self.out, "reproduce", self.manifest(), self.identity(), refusal, record=self._record, exact=True
        ) as made:
            self.check_inputs()
            return self._steps(made)

    def _steps(self, made: files.OutputDir) -> list[dict]:
        steps = self.build_steps()
        width = len(str(len(steps)))
        statuses = []
        t_all = time.perf_counter()
        for i, st in enumerate(steps, 1):
            d = self.out / st.key
            marker = d / STEP_FILE
            head = f"[{i:>{width}}/{len(steps)}] {st.key}: {st.title}"
            if marker.exists():
                info = json.loads(marker.read_text())
                self.say(f"{head}: done before ({info['seconds']:.1f} s), skipped")
                statuses.append(dict(info, status="done before"))
                continue
            self.say(head)
            d.mkdir(parents=True, exist_ok=True)
            partial = d / PARTIAL_FILE
            before = json.loads(partial.read_text()) if partial.exists() else {"seconds": 0.0, "invocations": 0}
            self._commands[st.key] = []
            t0 = time.perf_counter()
            try:
                st.fn()
            except BaseException:
                before["seconds"] += time.perf_counter() - t0
                before["invocations"] += 1
                files.atomic_write(partial, json.dumps(before))
                raise
            seconds = before["seconds"] + time.perf_counter() - t0
            info = {
                "step": st.key,
                "title": st.title,
                "items": st.items,
                "seconds": round(seconds, 3),
                "invocations": before["invocations"] + 1,
                "commands": self._commands.get(st.key, []),
                "finished": now(),
                **self.step_info(),
            }
            files.atomic_write(marker, json.dumps(info, indent=2))
            made.keep()
            if partial.exists():
                partial.unlink()
            self.say(f"{' ' * (width * 2 + 3)}done in {seconds:.1f} s")
            statuses.append(dict(info, status="run now"))
        self.say(f"all {len(steps)} steps finished ({time.perf_counter() - t_all:.1f} s in this invocation)")
        return statuses
