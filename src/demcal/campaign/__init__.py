"""demcal.campaign: study files, the SQLite store, executors, the workflow, the report.

Importing this package is light; the names below are loaded on first use.

- :class:`Study` (``schema``): the typed study, ``Study.from_dict`` / ``to_dict``;
  :func:`load_study`, :func:`dump_study`
- :class:`Store` (``store``): one SQLite row per simulation, resume and reuse
- :class:`LocalExecutor`, :class:`DaskExecutor`, :class:`SerialExecutor`,
  :class:`BatchExecutor` (``executors``)
- :class:`Campaign` (``workflow``): the study's route, its stages in ``stages`` (one
  module each, a frozen outcome each); :func:`plan`; ``BayesCampaign`` (``bayes``)
- :class:`Runner` (``runner``): one invocation's store, executor and decision log;
  :func:`run_seed`, the one seed rule
- :class:`CampaignResult` (``results``): the typed result; :func:`result_json`
- :func:`write_report` (``report``), :func:`write_exports` (``exports``)
- :func:`apply_preset` (``presets``); :func:`register` a virtual test (``tasks``)
"""

from __future__ import annotations

import importlib

_NAMES = {
    "Study": "schema", "load_study": "schema", "dump_study": "schema",
    "Store": "store",
    "LocalExecutor": "executors", "DaskExecutor": "executors",
    "SerialExecutor": "executors", "BatchExecutor": "executors",
    "make_executor": "executors",
    "Campaign": "workflow", "CampaignIncomplete": "runner", "plan": "workflow",
    "Runner": "runner", "run_seed": "runner",
    "CampaignResult": "results", "result_json": "results",
    "write_report": "report", "write_exports": "exports",
    "apply_preset": "presets", "register": "tasks",
}

__all__ = sorted(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"demcal.campaign.{_NAMES[name]}"), name)
    raise AttributeError(f"module 'demcal.campaign' has no attribute {name!r}")
