"""The experiment runner: declarative sweeps, local or Ray execution, resumable results.

- :mod:`.spec`: load and validate a YAML/TOML spec; enumerate its runs (:class:`Task`).
- :mod:`.registry`: scenarios, plain functions (params, seed) -> metrics, by name.
- :mod:`.seeds`: per-run seeds from the base seed and the run's parameters.
- :mod:`.sweep`: skip finished runs, schedule the rest, store each row as it finishes.
- :mod:`.backends`: local spawn process pool, or Ray actors.
- :mod:`.worker`: what runs in a worker: per-process model cache, timeouts, failures.
- :mod:`.store`: the JSONL results store, CSV export.
- :mod:`.report`: figures, Markdown summary, z- and t-tests.

The format and the statistics are in docs/experiments.md.
"""

from .registry import Scenario, scenario
from .spec import Spec, Task, load_spec, spec_from_dict
from .sweep import SweepSummary, run_sweep

__all__ = ["Scenario", "Spec", "SweepSummary", "Task", "load_spec", "run_sweep", "scenario",
           "spec_from_dict"]
