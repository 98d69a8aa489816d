"""One registry shape for every extension point.

Channel kinds, controller types, policy types, task sources, base regressors and
learners are each a :class:`Registry`: a name maps to a member (a class, usually), with
a one-line description for ``dadbench list``. Lookups of unknown names raise the one-line
:func:`~dadbench.errors.unknown_name` error with close matches. A registry can also load
members from a Python entry-point group (third-party plugins, as for learners); a plugin
that fails to import is kept in :meth:`Registry.broken` with its error instead of
breaking dadbench, and a built-in name wins over a plugin of the same name.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from importlib.metadata import entry_points
from typing import Any, Generic, TypeVar

from dadbench.errors import DadbenchError, first_line, unknown_name

T = TypeVar("T")


class Registry(Generic[T]):
    """Names to members, one kind of thing per registry.

    Parameters
    ----------
    kind : str
        What a member is, in messages ("policy type", "learner", ...).
    group : str or None
        Entry-point group whose entries join the registry when first read.
    """

    def __init__(self, kind: str, *, group: str | None = None):
        self.kind = kind
        self.group = group
        self._members: dict[str, T] = {}
        self._descriptions: dict[str, str] = {}
        self._broken: dict[str, str] = {}
        self._plugins_loaded = group is None

    def register(self, name: str, member: T | None = None, *,
                 description: str | None = None) -> Any:
        """Add ``member`` under ``name``; without ``member``, a decorator that does so.

        Parameters
        ----------
        name : str
            The name (an id).
        member : object or None
            The member.
        description : str or None
            One line for ``dadbench list``.

        Returns
        -------
        object
            ``member``, or the decorator.

        Raises
        ------
        ValueError
            A second member under the same name.
        """
        def add(obj: T) -> T:
            if name in self._members:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            self._members[name] = obj
            self._descriptions[name] = (description if description is not None
                                        else str(getattr(obj, "description", "") or ""))
            return obj

        return add if member is None else add(member)

    def _load_plugins(self) -> None:
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for ep in entry_points(group=self.group):
            if ep.name in self._members:
                continue  # a built-in name wins
            try:
                obj = ep.load()
            except Exception as exc:  # a broken plugin must not break dadbench
                self._broken[ep.name] = f"{type(exc).__name__}: {first_line(exc)}"
                continue
            self._members[ep.name] = obj
            self._descriptions[ep.name] = str(getattr(obj, "description", "") or "")

    def get(self, name: str) -> T:
        """The member called ``name``; an unknown or broken name is a one-line error.

        Parameters
        ----------
        name : str
            The name.

        Returns
        -------
        object

        Raises
        ------
        DadbenchError
            An unknown or broken name.
        """
        self._load_plugins()
        if name in self._members:
            return self._members[name]
        if name in self._broken:
            raise DadbenchError(f"{self.kind} {name!r} failed to load ({self._broken[name]}): "
                                "fix or uninstall it")
        raise unknown_name(self.kind, str(name), self.names())

    def names(self) -> list[str]:
        """Every member's name, in registration order (plugins last)."""
        self._load_plugins()
        return list(self._members)

    def items(self) -> list[tuple[str, T]]:
        """Every (name, member), in registration order (plugins last).

        Returns
        -------
        list of tuple
        """
        self._load_plugins()
        return list(self._members.items())

    def describe(self) -> dict[str, str]:
        """Name to one-line description; a broken plugin shows its error."""
        self._load_plugins()
        out = dict(self._descriptions)
        out.update({n: f"(failed to load: {e})" for n, e in self._broken.items()})
        return out

    def broken(self) -> dict[str, str]:
        """Entry points that failed to load: name to error."""
        self._load_plugins()
        return dict(self._broken)

    def __contains__(self, name: object) -> bool:
        self._load_plugins()
        return name in self._members

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def build(self, name: str, *args, **kwargs) -> Any:
        """``get(name)(*args, **kwargs)``: a member class instantiated.

        Parameters
        ----------
        name : str
            The name.
        *args
            Positional arguments of the constructor.
        **kwargs
            Keyword arguments of the constructor.

        Returns
        -------
        object
        """
        factory: Callable[..., Any] = self.get(name)  # type: ignore[assignment]
        return factory(*args, **kwargs)
