"""A small name -> object registry, used for costs (and later backends, robots)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from .exceptions import RedresError

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps snake_case names to registered objects.

    Args:
        kind: What the registry holds, used in error messages ("cost").
        not_found: Exception class raised by :meth:`get` for an unknown name.
        name_attribute: The attribute of a registered object that :meth:`register` sets to its
            name (so that the name is written once, in the decorator), or None.
    """

    def __init__(self, kind: str, not_found: type[RedresError] = RedresError, name_attribute: str | None = None):
        self.kind = kind
        self._not_found = not_found
        self._name_attribute = name_attribute
        self._entries: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator that registers an object under ``name`` (and sets its name attribute, if any).

        Raises:
            ValueError: If ``name`` is taken or not a snake_case identifier, or the object is
                registered under another name.
        """
        if not name.isidentifier() or name != name.lower():
            raise ValueError(f"{self.kind} name {name!r} must be a snake_case identifier")

        def decorate(obj: T) -> T:
            if name in self._entries and self._entries[name] is not obj:
                raise ValueError(f"a {self.kind} named {name!r} is already registered")
            others = [key for key, entry in self._entries.items() if entry is obj and key != name]
            if others:
                raise ValueError(f"this {self.kind} is already registered as {others[0]!r}")
            if self._name_attribute is not None:
                setattr(obj, self._name_attribute, name)
            self._entries[name] = obj
            return obj

        return decorate

    def get(self, name: str) -> T:
        """The object registered as ``name``.

        Raises:
            RedresError: (the registry's ``not_found`` class) naming the known entries.
        """
        try:
            return self._entries[name]
        except KeyError:
            raise self._not_found(
                f"no {self.kind} named {name!r}; known: {', '.join(self.available()) or 'none'}"
            ) from None

    def available(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.available())
