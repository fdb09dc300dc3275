"""Data layer: the typed model, the compact-format loader, the importer of the published layout, fetch."""

from .compact import load_household
from .errors import DataError
from .model import HOME_ID, Day, Household, HouseholdInfo, Move, Node, ScheduleEntry
from .paths import load_households, parse_households, resolve_data_root

__all__ = [
    "HOME_ID",
    "DataError",
    "Day",
    "Household",
    "HouseholdInfo",
    "Move",
    "Node",
    "ScheduleEntry",
    "load_household",
    "load_households",
    "parse_households",
    "resolve_data_root",
]
