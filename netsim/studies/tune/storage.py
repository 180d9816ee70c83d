"""Where a study lives (an Optuna journal file or RDB URL), what defines it (its setup
fingerprint, kept in the study as its manifest and settled by netsim/studies/: refused if it changes),
stale trials of dead processes, and the per-batch sampler."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import numpy as np

from netsim import studies
from netsim.core.errors import UserError
from netsim.studies.identity import identity
from netsim.studies.manifest import settle

OWNER_ATTR = "netsim_owner"
SETUP_ATTR = "netsim_setup"


def _redact(url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:
        return url


def one_line(exc: BaseException) -> str:
    """An exception as one line: ``Type: first line of its message``."""
    text = str(exc).strip().splitlines()
    msg = text[0] if text else ""
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def open_storage(url: str | None, out: Path):
    """(storage, description). Default: a journal file DIR/study.journal."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if url is None or ("://" not in url and url.endswith((".journal", ".log"))):
        path = out / "study.journal" if url is None else Path(url)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path))), f"journal file {path}"
        except Exception as exc:
            raise UserError(f"--storage {path}: cannot open the journal file ({one_line(exc)})") from None
    try:
        storage = optuna.storages.RDBStorage(url)
    except Exception as exc:
        raise UserError(f"--storage {_redact(url)}: cannot open ({one_line(exc)})") from None
    return storage, _redact(url)


def setup_fingerprint(sc, episodes: int, protocol: str, objective: str) -> dict:
    """What defines a study's objectives: the resolved scenario without the tuned keys (the fields of
    the protocol's search space in its section) and the run settings that cannot move them (every study
    role but the seed's), plus episodes, protocol and objective."""
    from netsim.protocols import PROTOCOLS
    from netsim.studies.tune.space import protocol_space

    data = identity(sc, studies.SETUP)  # the model and the seed (netsim/studies/identity.py)
    section = PROTOCOLS.get(protocol).section
    if section is not None and section in data["protocol"]:
        kept = dict(data["protocol"][section])
        for d in protocol_space(protocol, sc):
            kept.pop(d.field, None)
        data["protocol"] = {**data["protocol"], section: kept}
    return {"scenario": data, "episodes": int(episodes), "protocol": protocol, "objective": objective}


def _through_schema(setup: dict) -> dict:
    """``setup`` as today's schema reads it: a scenario field added since the study was made takes its
    default (as :func:`netsim.studies.identity.recorded` does for the point studies), so a new key with
    a default that keeps the numbers does not refuse the studies made before it. ``setup`` unchanged if
    it no longer builds (it then differs)."""
    from netsim.scenario import config

    try:
        sc = config.build(dict(setup["scenario"]))
        again = setup_fingerprint(sc, int(setup["episodes"]), str(setup["protocol"]), str(setup["objective"]))
    except (UserError, KeyError, TypeError, ValueError):
        return setup
    return {**setup, "scenario": again["scenario"]}


def relevant_setup(setup: dict) -> dict:
    """``setup`` without the parameter sections of protocols other than the tuned one (they cannot move
    its objectives), read through today's schema (:func:`_through_schema`), so that registering a
    protocol or adding a key with a default does not refuse the studies made before it."""
    return _tuned_sections_only(_through_schema(_tuned_sections_only(setup)))


def _tuned_sections_only(setup: dict) -> dict:
    from netsim.protocols import PROTOCOLS

    name = str(setup.get("protocol", ""))
    section = PROTOCOLS.get(name).section if name in PROTOCOLS else None
    scen = dict(setup.get("scenario", {}))
    proto = scen.get("protocol")
    if isinstance(proto, dict):
        scen["protocol"] = {k: v for k, v in proto.items() if k == section or not isinstance(v, dict)}
    return {**setup, "scenario": scen}


class SetupRecord:
    """The study's manifest (a :class:`netsim.studies.Store`): its setup fingerprint, kept in the Optuna
    study's user attribute :data:`SETUP_ATTR` (so a journal file and an RDB study hold it alike)."""

    def __init__(self, study):
        self.study = study

    def read(self) -> dict | None:
        return self.study.user_attrs.get(SETUP_ATTR)

    def write(self, record) -> None:
        self.study.set_user_attr(SETUP_ATTR, dict(record))


def settle_setup(study, setup: dict, where: str) -> None:
    """Record ``setup`` in a new study; refuse (one line naming up to four differing keys) a study made
    with another one (compared by :func:`relevant_setup`) or one that netsim tune did not make."""
    store = SetupRecord(study)
    if store.read() is None:
        if study.get_trials(deepcopy=False):
            raise UserError(f"{where} was not made by netsim tune; use another --study")
        store.write(setup)
        return
    mine = relevant_setup(setup)

    def refusal(old: dict, key: str) -> str:
        keys = ", ".join(studies.differing(old, mine)[:4])
        return f"{where} was made with other settings ({keys}); use the same ones, or another --study / --out"

    settle(store, mine, refusal, plan=relevant_setup, exact=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_stale_trials(study, storage) -> int:
    """Mark FAIL the RUNNING trials left by a dead ``netsim tune`` process of this host."""
    from optuna.trial import TrialState

    host, n = socket.gethostname(), 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = t.user_attrs.get(OWNER_ATTR, "")
        h, _, pid = owner.rpartition(":")
        if h == host and pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
            n += 1
    return n


def make_sampler(seed: int, finished: int, startup: int, candidates: int):
    """The TPE sampler for the batch asked after ``finished`` finished trials (see module doc)."""
    import optuna

    batch_seed = int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(finished)]).generate_state(1)[0])
    return optuna.samplers.TPESampler(
        seed=batch_seed, n_startup_trials=startup, n_ei_candidates=candidates, multivariate=False, constant_liar=True
    )
