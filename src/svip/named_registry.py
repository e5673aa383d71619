"""A read-only mapping of declarations by name, in file order, whose look-up error names the
file and what it declares (the base of the object and task registries)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

T = TypeVar("T")


class NamedRegistry(Mapping[str, T], Generic[T]):
    """Declarations of one kind (`kind`, e.g. 'object') by name, from the file `source`."""

    kind = "entry"

    def __init__(self, specs: dict[str, T], source: str) -> None:
        self.source = source
        self._specs = dict(specs)

    def __getitem__(self, name: str) -> T:
        if name not in self._specs:
            raise KeyError(f"unknown {self.kind} {name!r}; {self.source} declares: {self._known()}")
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def _known(self) -> str:
        return ", ".join(self._specs)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)
