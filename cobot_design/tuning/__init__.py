"""Tuning: gain searches over simulated runs."""

from .search import SearchResult, coordinate_search

__all__ = ["SearchResult", "coordinate_search"]
