"""G1/G2 curators behind one interface: ``offline`` (default), ``label`` (ablation), ``llm``."""

from __future__ import annotations

from .base import Curation, Curator, Goal, Segment, segment_of, snake
from .label import LabelCurator, label_at
from .offline import OfflineCurator

__all__ = ["Curation", "Curator", "Goal", "Segment", "segment_of", "snake", "LabelCurator", "label_at",
           "OfflineCurator"]
