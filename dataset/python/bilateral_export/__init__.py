"""Export recorded bilateral-control trial sets to LeRobot v3.0, robomimic and ACT datasets.

Driven by each set's ``schema.json`` (field roles, units, rates), so the exporter follows the
recorder's layout instead of hard-coding column names. Entry point: ``python -m
bilateral_export`` (see :mod:`bilateral_export.cli`); library use: :func:`build_plan` then one
of the writers.
"""

from .act import write_act
from .episodes import ExportPlan, build_plan
from .errors import ExportError
from .lerobot import write_lerobot
from .robomimic import write_robomimic

__all__ = [
    "ExportError",
    "ExportPlan",
    "build_plan",
    "write_act",
    "write_lerobot",
    "write_robomimic",
]
