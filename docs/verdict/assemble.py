"""Collect the verdict's finished tunings (docs/VERDICT.md, "Tuning, identical for every arm").

    python docs/verdict/assemble.py [RUNS_TUNE]     # default runs/verdict/tune

For every finished study ``RUNS_TUNE/<profile>-<arm>/`` (one with its validated ``best.yaml``, i.e. a
``validation.csv`` beside it): copies its outputs,
without the Optuna journal and the validation cache, to ``docs/verdict/tune/<profile>-<arm>/``, and writes
``docs/verdict/tuned-<profile>.yaml``: each arm's validated pick under the section its arm runs with in
the evaluation (the plan's ``arms``: the CADIC estimators as ``cadic_rt`` / ``cadic_pred_rt`` /
``cadic_ack_rt``, SISA+PC as ``sisa_pc_rt``), with the arm's estimator where the tuning fixed it.
Unfinished studies are listed and left out. Run from the repository root."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
KEEP = ("best.yaml", "best_train.yaml", "pareto.csv", "pareto.png", "scenario.yaml", "trials.csv", "tune.json")
KEEP += ("validation.csv",)
#: arm -> (section the tuning wrote, the estimator the tuning fixed, or None)
TUNED_AS = {
    "cadic_true": ("cadic", "true"),
    "cadic_predicted": ("cadic", "predicted"),
    "cadic_predicted_ack": ("cadic", "predicted_ack"),
}


def pick(best: Path) -> dict:
    """The ``protocol.<section>.<key>: value`` lines of a ``best.yaml``."""
    data = yaml.safe_load(best.read_text()) or {}
    return {k: v for k, v in data.items() if k.startswith("protocol.")}


def under_arm(arm: str, protocol: str, values: dict) -> dict:
    """``values`` moved from the section the tuning wrote to ``protocol.<protocol>``."""
    written, chi = TUNED_AS.get(arm, (protocol, None))
    out = {}
    if chi is not None:
        out[f"protocol.{protocol}.chi"] = chi
    for key, value in values.items():
        _, section, field = key.split(".", 2)
        if section not in (written, protocol):
            raise SystemExit(f"{key}: arm {arm} was expected to tune protocol.{written}")
        out[f"protocol.{protocol}.{field}"] = value
    return out


def main(argv: list[str]) -> int:
    runs = Path(argv[0]) if argv else Path("runs/verdict/tune")
    plan = yaml.safe_load((HERE / "plan.yaml").read_text())
    arms = {a: spec["protocol"] for a, spec in plan["arms"].items() if spec["tuned"]}
    for profile in plan["profiles"]:
        lines, missing = [], []
        for arm, protocol in arms.items():
            src, dst = runs / f"{profile}-{arm}", HERE / "tune" / f"{profile}-{arm}"
            if (src / "best.yaml").is_file() and (src / "validation.csv").is_file():
                dst.mkdir(parents=True, exist_ok=True)
                for name in KEEP:
                    if (src / name).is_file():
                        shutil.copy2(src / name, dst / name)
            if not (dst / "validation.csv").is_file():
                missing.append(arm)
                continue
            for key, value in under_arm(arm, protocol, pick(dst / "best.yaml")).items():
                lines.append(
                    f"{key}: {yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"
                )
        head = [
            f"# The tuned sections of docs/VERDICT.md's arms, {profile} profile: each arm's validated pick",
            f"# (docs/verdict/tune/{profile}-<arm>/best.yaml) under the section the arm runs with",
            "# (docs/verdict/plan.yaml). Written by docs/verdict/assemble.py.",
        ]
        if missing:
            head.append(f"# Not tuned yet: {', '.join(missing)}.")
        (HERE / f"tuned-{profile}.yaml").write_text("\n".join(head + lines) + "\n")
        waiting = f"; waiting for {', '.join(missing)}" if missing else ""
        print(f"tuned-{profile}.yaml: {len(arms) - len(missing)} arms{waiting}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
