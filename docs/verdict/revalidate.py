"""Re-evaluate each CADIC tuning's validated pick with the current code on its 200 validation episodes
(docs/VERDICT.md, "Deviations"): prints IDENTICAL when the failed fraction, mean and maximum cost equal
the tuning's validation.csv to the bit. Run from the repository root: python docs/verdict/revalidate.py"""

import csv
import subprocess
import tempfile
from pathlib import Path

import netsim

CHI = {"cadic_true": "true", "cadic_predicted": "predicted", "cadic_predicted_ack": "predicted_ack"}
OBJECTIVES = ("validated_objective_failed", "validated_objective_mean", "validated_objective_max")

for d in sorted(Path("docs/verdict/tune").iterdir()):
    profile, arm = d.name.split("-", 1)
    if arm not in CHI:
        continue
    chosen = next(r for r in csv.DictReader(open(d / "validation.csv")) if r["validated_chosen"] == "True")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / d.name
        cmd = ["netsim", "run", f"scenarios/{profile}-n15.yaml", "--set", "seed=6102", "--episodes", "200"]
        cmd += ["--protocols", "cadic", "--set", f"protocol.cadic.chi={CHI[arm]}", "--set-file", str(d / "best.yaml")]
        subprocess.run([*cmd, "--out", str(out), "--quiet", "--no-figures"], check=True, stdout=subprocess.DEVNULL)
        plants = netsim.open_run(out).plants
        cost, failed = plants["cost"].to_numpy(), plants["failed"].to_numpy(zero_copy_only=False)
        got = (failed.mean(), cost.mean(), cost.max())
    want = tuple(float(chosen[k]) for k in OBJECTIVES)
    same = all(a == b for a, b in zip(got, want, strict=True))
    print(d.name, "trial", chosen["number"], "tuning:", want, "now:", got, "IDENTICAL" if same else "DIFFERENT")
