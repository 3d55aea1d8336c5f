"""Datasets for history-aware learners: window specs and the in-memory window loader."""

from lerobot_histcql.data.history import history_delta_timestamps, history_indices
from lerobot_histcql.data.in_memory import InMemoryWindowDataset

__all__ = ["InMemoryWindowDataset", "history_delta_timestamps", "history_indices"]
