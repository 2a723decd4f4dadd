"""bsr-bench: fixed benchmark suites for comparing optimizers on bsr-gym's envs.

A suite (:mod:`bsr_gym.suites.suite`, shipped as TOML in ``data/``) fixes the tasks, budgets,
seeds and targets; :mod:`bsr_gym.suites.run` runs each (task, optimizer, seed) as a resumable run
folder; :mod:`bsr_gym.suites.records` keeps the best-so-far curves, and the built-in optimizers'
ship as references; :mod:`bsr_gym.suites.report` compares them. ``bsr-gym bench-opt`` does all
of it (docs/benchmark.md).
"""
from bsr_gym.suites.records import Curve, Record, load_record, references
from bsr_gym.suites.report import write_report
from bsr_gym.suites.run import Cell, run_suite
from bsr_gym.suites.suite import Suite, Task, load_suite, shipped

__all__ = ["Cell", "Curve", "Record", "Suite", "Task", "load_record", "load_suite", "references", "run_suite", "shipped",
           "write_report"]
