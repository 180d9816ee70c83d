"""One mechanism for studies: a directory of point runs with a manifest that records the plan.

A study (``netsim sweep``, ``capacity``, ``ablate``, ``reproduce``, ``tune``) is a plan over it:

* :mod:`~netsim.studies.identity`: which settings make two runs different, read from the schema (the
  ``study`` tag of a scenario field), and the identity of a point run
  (:func:`netsim.studies.identity.identity`);
* :mod:`~netsim.studies.manifest`: the record of a plan in its directory (a YAML or JSON file, or any
  store with ``read`` / ``write``), and the refusal (one line, exit 2) of a directory that holds
  another plan; :func:`~netsim.studies.manifest.open_study` owns the directory and settles it;
* :mod:`~netsim.studies.points`: the point run directories: refused if they hold another run, reused
  when finished, resumed where the runner stopped.

Light on import (the runner imports the identity): nothing here imports the runner or pyarrow at
module level."""

from __future__ import annotations

from netsim.studies.identity import MODEL, ROLES, RUN, SETUP, TAG, differing, keys, roles
from netsim.studies.manifest import Manifest, Store, first_difference, open_study
from netsim.studies.points import check_point, holds, run_point, seed_point

__all__ = [
    "MODEL",
    "ROLES",
    "RUN",
    "SETUP",
    "TAG",
    "Manifest",
    "Store",
    "check_point",
    "differing",
    "first_difference",
    "keys",
    "open_study",
    "roles",
    "holds",
    "run_point",
    "seed_point",
]
