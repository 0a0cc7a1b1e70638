"""A small bounded mapping for the in-process caches (solvers, NLPs, hybrid models, kernel maps)."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, Callable, Hashable


def freeze(value: Any) -> Hashable:
    """A hashable stand-in for an option value: dicts become sorted (key, value) tuples, lists and
    tuples become tuples, recursively; sets become sorted tuples. Hashable values pass unchanged."""
    if isinstance(value, dict):
        return tuple(sorted((k, freeze(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    if isinstance(value, (set, frozenset)):
        return tuple(sorted(freeze(v) for v in value))
    return value


class LRUDict(OrderedDict):
    """``dict`` that keeps at most ``maxsize`` entries, evicting the least recently used one.

    Reading (``d[key]``, ``get``) or writing an entry makes it the most recent; ``key in d`` does not.
    """

    def __init__(self, maxsize: int = 16):
        if maxsize < 1:
            raise ValueError(f"maxsize must be at least 1, got {maxsize}")
        super().__init__()
        self.maxsize = maxsize

    def __getitem__(self, key):
        value = super().__getitem__(key)
        self.move_to_end(key)
        return value

    def get(self, key, default=None):
        return self[key] if key in self else default

    def __setitem__(self, key, value):
        super().__setitem__(key, value)
        self.move_to_end(key)
        while len(self) > self.maxsize:
            self.popitem(last=False)

    def get_or_build(self, key, build: Callable[[], Any]):
        """The entry for ``key``, built by ``build()`` (and stored) on a miss."""
        if key in self:
            return self[key]
        value = build()
        self[key] = value
        return value
