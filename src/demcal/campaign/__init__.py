"""demcal.campaign: study files, the SQLite store, executors, the workflow, the report.

Importing this package is light; the names below are loaded on first use.

- :class:`Study` (``schema``): the typed study, ``Study.from_dict`` / ``to_dict``;
  :func:`load_study`, :func:`dump_study`
- :class:`Store` (``store``): one SQLite row per simulation, resume and reuse
- :class:`LocalExecutor`, :class:`DaskExecutor`, :class:`SerialExecutor` (``executors``)
- :class:`Campaign` (``workflow``): the study's workflow; :func:`plan`
- :func:`write_report` (``report``), :func:`write_exports` (``exports``)
- :func:`apply_preset` (``presets``); :func:`register` a virtual test (``tasks``)
"""

from __future__ import annotations

import importlib

_NAMES = {
    "Study": "schema", "load_study": "schema", "dump_study": "schema",
    "Store": "store",
    "LocalExecutor": "executors", "DaskExecutor": "executors",
    "SerialExecutor": "executors", "make_executor": "executors",
    "Campaign": "workflow", "CampaignIncomplete": "workflow", "plan": "workflow",
    "write_report": "report", "write_exports": "exports",
    "apply_preset": "presets", "register": "tasks",
}

__all__ = sorted(_NAMES)


def __getattr__(name):
    if name in _NAMES:
        return getattr(importlib.import_module(f"demcal.campaign.{_NAMES[name]}"), name)
    raise AttributeError(f"module 'demcal.campaign' has no attribute {name!r}")
