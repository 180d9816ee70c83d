"""``netsim reproduce``: every result of the paper's Main Results section, from scratch, into one
directory, with a report.

The simulator is driven only through the ``netsim`` command itself (``netsim.cli.main`` called in
this process with ``run``, ``tune`` and ``ablate`` argument lists); the figures and tables are built
by :mod:`netsim.analysis.paper` from the directories those commands write. Nothing is cached between
invocations except those directories. The point runs are ``netsim run --no-figures``: the report
links the items' figures only (``netsim plot RUN`` draws a run's own).

Layout of ``--out DIR`` (every step has its own subdirectory; a finished step holds
``reproduce-step.json`` and is skipped when the command is run again, an unfinished one is resumed:
``netsim run``, ``tune`` and ``ablate`` resume on the same ``--out``)::

    item1-interarrival/          item 1: runs/plant{1,2}-{k}ms (Ideal), interarrival.png/.csv/.md
    tune/authors-n15/            items 2, 5: CADIC re-tuned on the authors' profile
    tune/paper-n15{,-predicted,-predicted-ack}/
                                 item 2: CADIC re-tuned on the paper profile with χ true, predicted,
                                 predicted_ack (--validate: best.yaml is the validated pick)
    runs/{authors,paper}-n15.variants.yaml
                                 the sections of the CADIC variants (netsim/protocols/variants/cadic_variants.py)
                                 from those best.yaml files (fixed once written)
    runs/{authors,paper}-n15/    items 2, 4, 6, 7: the paper's eight protocols at N = 15 and the
                                 variants (authors: cadic_rt; paper: cadic_rt, cadic_pred,
                                 cadic_pred_rt, cadic_ack, cadic_ack_rt); items 4, 6, 7 read the eight
    item2-n15/                   item 2: cost and BLER CCDFs, control and paired tables
                                 ("cadic (re-tuned)": the paper run's cadic_rt)
    estimators/                  summary (issue #14): CADIC per profile and cost estimate, paper's and
                                 re-tuned parameters, against SISA (netsim.analysis.paper.estimators)
    runs/trace-cadic/            item 3: one traced episode of CADIC, authors profile
    item3-cadic/                 item 3: policy curves, one plant's trace
    runs/{authors,paper}-n{10,20}/  items 4, 6, 7
    item4-density/               item 4: 99% and 99.9% cost vs N
    tune/authors-n{10,20}/       item 5: tuning at the other densities
    item5-sensitivity/           item 5: runs/test-nB (one world per execution N: the parameters of
                                 each train N A as the CADIC variant cadic_tA), the train x test table
    item6-execution-cost/        item 6: sensing / signalling counters beside the paper's formulas
    item7-usage/                 item 7: sub-band balance at N = 20, transmissions relative to SISA
    ablation/                    netsim ablate authors-n15 paper-n15
    report.md                    everything stitched together (rewritten on every invocation)

``--quick`` and ``--full`` differ only in :class:`Sizes`.

Modules: :mod:`~netsim.studies.reproduce.steps` (the generic resumable step runner),
:mod:`~netsim.studies.reproduce.plan` (the paper's plan: the sizes and the steps),
:mod:`~netsim.studies.reproduce.report` (report.md); the command's arguments are in :mod:`netsim.commands.reproduce`.
"""

from __future__ import annotations

from netsim.studies.reproduce.plan import (
    DENSITIES,
    FULL,
    MAX_BATCH,
    MIN_BATCH,
    PAPER_TUNINGS,
    PROFILES,
    QUICK,
    SIZES,
    TINY,
    VARIANTS,
    Reproduction,
    Sizes,
    default_scenarios,
    paper_protocols,
    variants_file,
)
from netsim.studies.reproduce.report import ITEM_DIRS, write_report
from netsim.studies.reproduce.steps import (
    CMD_FILE,
    LOG_FILE,
    PARTIAL_FILE,
    STATE_FILE,
    STEP_FILE,
    Step,
    StepRunner,
    now,
)

__all__ = [
    "default_scenarios",
    "DENSITIES",
    "FULL",
    "MAX_BATCH",
    "MIN_BATCH",
    "PAPER_TUNINGS",
    "PROFILES",
    "QUICK",
    "SIZES",
    "TINY",
    "VARIANTS",
    "Reproduction",
    "Sizes",
    "paper_protocols",
    "variants_file",
    "ITEM_DIRS",
    "write_report",
    "CMD_FILE",
    "LOG_FILE",
    "PARTIAL_FILE",
    "STATE_FILE",
    "STEP_FILE",
    "Step",
    "StepRunner",
    "now",
]
