"""``omms tune``: run (or resume) a study described by a :class:`~omms.tune.spec.TuneSpec`.

:func:`tune` checks what the spec cannot (optuna, the folder), connects to the Dask
scheduler if one is given, opens the study (omms.tune.study), runs its trials, and writes
its outputs (omms.tune.outputs).
"""
from __future__ import annotations

import contextlib
import os
import time
from typing import Callable

from .. import batch
from ..config import ConfigError
from .outputs import TuneResult, write_outputs
from .runs import Runner
from .spec import TuneSpec
from .study import (TuneProgress, best_trial, check_folder, hold, make_folder, open_study,
                    record_of, require_optuna, run_study)

__all__ = ["tune"]


def tune(spec: TuneSpec, *, progress: Callable[[TuneProgress], None] | None = None,
         notify: Callable[[str], None] | None = None) -> TuneResult:
    """Run (or resume) the study ``spec`` into ``spec.out_dir`` and write its outputs.

    Parameters
    ----------
    spec : TuneSpec
        The study (checked when it was made).
    progress : callable, optional
        Called after each trial with a :class:`~omms.tune.study.TuneProgress`.
    notify : callable, optional
        Called with each message (by default stderr).

    Raises
    ------
    ConfigError
        Bad inputs (the spec's, before anything is written), optuna missing, a folder
        holding another study or other files, no trial of the study complete.
    """
    if not isinstance(spec, TuneSpec):
        raise TypeError(f"tune(spec, *, progress=None, notify=None): the study is a TuneSpec, "
                        f"got {type(spec).__name__}")
    say = notify or batch.to_stderr
    optuna = require_optuna(spec.sampler)
    record = record_of(spec)
    check_folder(spec, record)
    t_start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = (stack.enter_context(batch.connect(spec.scheduler, spec.connect_timeout))
                  if spec.scheduler else None)
        make_folder(spec, record)
        study = open_study(spec, optuna, say)
        runner = _runner(spec, client, say)
        stats = run_study(study, spec, runner, say=say, progress=progress)
        wall = time.perf_counter() - t_start
        if best_trial(study) is None:
            raise ConfigError("tune", f"no trial of the study in {spec.out_dir} has "
                              "completed; rerun with more --trials")
        # Two processes of one study may end together: one writes the outputs at a time.
        with hold(spec.out_dir):
            return write_outputs(study, spec=spec, runner=runner, stats=stats, wall=wall)


def _runner(spec: TuneSpec, client, say: Callable[[str], None]) -> Runner:
    if client is not None:
        return Runner(workers=max(1, sum(client.nthreads().values())), client=client,
                      say=say, where=f"Dask scheduler {spec.scheduler}")
    n = spec.workers or os.cpu_count() or 1
    return Runner(workers=n, client=None, say=say,
                  where="in this process" if n == 1 else f"{n} local processes")
