"""Registries: the one place each extension point's kinds are listed.

A trajectory kind, a controller kind and a plant model are each a pydantic model with a literal
``kind`` field. Each family has one :class:`Registry`; adding a kind is one ``@REGISTRY.register``
on its class. Everything else reads the registry: the scenario schema (a discriminated union of
the registered classes, so an unknown kind is pydantic's own error naming the field), the JSON
schema, the CLI's choices, the GUI's dropdowns and the simulation's dispatch.

Registration is scoped where it must be undone (tests): ``with REGISTRY.registered(MyKind): ...``
adds a kind and removes it on exit, rebuilding the models that embed the union both times.

What a kind declares on its class (a controller's label, hue, regulated point) is read through
live views, :meth:`Registry.view` (``kind -> value``) and :meth:`Registry.selection` (the kinds a
test accepts), which read the registry on every access: a kind registered later is in them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Annotated, Any, Generic, TypeVar, Union, overload

from pydantic import BaseModel, Field, GetCoreSchemaHandler
from pydantic_core import CoreSchema

from .errors import ScenarioError

__all__ = ["Registry", "KindView", "KindSelection"]

M = TypeVar("M", bound=BaseModel)
V = TypeVar("V")


class Registry(Generic[M]):
    """The registered kinds of one extension point, keyed by their ``kind`` literal.

    Parameters
    ----------
    what : str
        What a kind is, for messages (``"trajectory"``, ``"controller"``, ``"plant"``).
    """

    def __init__(self, what: str) -> None:
        self.what = what
        self._classes: dict[str, type[M]] = {}
        self._dependents: list[type[BaseModel]] = []

    # -- declaring kinds ----------------------------------------------------------------------
    def register(self, cls: type[M]) -> type[M]:
        """Class decorator: add ``cls`` under its ``kind`` default; a taken kind is an error."""
        kind = self.kind_of(cls)
        if kind in self._classes and self._classes[kind] is not cls:
            raise ValueError(f"{self.what} kind {kind!r} is already registered by {self._classes[kind].__name__}")
        self._classes[kind] = cls
        self._rebuild()
        return cls

    def unregister(self, cls: type[M]) -> None:
        """Remove ``cls`` (the undo of :meth:`register`)."""
        kind = self.kind_of(cls)
        if self._classes.get(kind) is cls:
            del self._classes[kind]
            self._rebuild()

    @contextmanager
    def registered(self, cls: type[M]) -> Iterator[type[M]]:
        """Register ``cls`` for the duration of a ``with`` block (for tests and experiments)."""
        self.register(cls)
        try:
            yield cls
        finally:
            self.unregister(cls)

    @staticmethod
    def kind_of(cls: type[BaseModel]) -> str:
        """The ``kind`` literal of a model class (its field's default)."""
        field = cls.model_fields.get("kind")
        if field is None or not isinstance(field.default, str):
            raise TypeError(f'{cls.__name__} needs a field `kind: Literal[...] = "..."`')
        return field.default

    # -- reading ------------------------------------------------------------------------------
    def kinds(self) -> tuple[str, ...]:
        """The registered kinds, in registration order."""
        return tuple(self._classes)

    def classes(self) -> tuple[type[M], ...]:
        """The registered classes, in registration order."""
        return tuple(self._classes.values())

    def __contains__(self, kind: object) -> bool:
        return kind in self._classes

    def get(self, kind: str, field: str = "kind") -> type[M]:
        """The class of ``kind``; an unknown kind is a :class:`ScenarioError` listing the known ones."""
        try:
            return self._classes[kind]
        except KeyError:
            raise ScenarioError(
                field, f"unknown {self.what} kind {kind!r}; choose one of {', '.join(self._classes)}"
            ) from None

    def create(self, kind: str, **values: Any) -> M:
        """A validated instance of ``kind`` (defaults for everything not given)."""
        return self.get(kind).model_validate(values)

    def view(self, read: Callable[[type[M]], V]) -> KindView[M, V]:
        """A live read-only mapping ``kind -> read(cls)`` over the registered kinds."""
        return KindView(self, read)

    def selection(self, keep: Callable[[type[M]], bool]) -> KindSelection[M]:
        """The registered kinds whose class ``keep`` accepts, in registration order, read live."""
        return KindSelection(self, keep)

    # -- the pydantic field -------------------------------------------------------------------
    def field(self) -> _RegistryUnion:
        """Annotation metadata: ``x: Annotated[Base, REGISTRY.field()]`` validates as the
        discriminated union of the registered classes (re-read whenever a kind is added)."""
        return _RegistryUnion(self)

    def depends(self, model: type[BaseModel]) -> type[BaseModel]:
        """Class decorator for a model with a :meth:`field`: rebuilt when the kinds change."""
        self._dependents.append(model)
        return model

    def _rebuild(self) -> None:
        for model in self._dependents:
            model.model_rebuild(force=True)


class KindView(Mapping[str, V], Generic[M, V]):
    """:meth:`Registry.view`: ``kind -> read(cls)``, read from the registry on every access."""

    def __init__(self, registry: Registry[M], read: Callable[[type[M]], V]) -> None:
        self._registry = registry
        self._read = read

    def __getitem__(self, kind: str) -> V:
        if kind not in self._registry:
            raise KeyError(kind)
        return self._read(self._registry.get(kind))

    def __iter__(self) -> Iterator[str]:
        return iter(self._registry.kinds())

    def __len__(self) -> int:
        return len(self._registry.kinds())

    def __repr__(self) -> str:
        return f"KindView({dict(self)!r})"


class KindSelection(Sequence[str], Generic[M]):
    """:meth:`Registry.selection`: the kinds whose class ``keep`` accepts, read on every access."""

    def __init__(self, registry: Registry[M], keep: Callable[[type[M]], bool]) -> None:
        self._registry = registry
        self._keep = keep

    def _kinds(self) -> tuple[str, ...]:
        return tuple(kind for kind in self._registry.kinds() if self._keep(self._registry.get(kind)))

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[str]: ...
    def __getitem__(self, index: int | slice) -> str | Sequence[str]:
        return self._kinds()[index]

    def __len__(self) -> int:
        return len(self._kinds())

    def __repr__(self) -> str:
        return f"KindSelection({self._kinds()!r})"


class _RegistryUnion:
    """Pydantic hook: the schema of a field is the registry's union at model build time."""

    def __init__(self, registry: Registry[Any]) -> None:
        self.registry = registry

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
        classes = self.registry.classes()
        if not classes:
            raise TypeError(f"no {self.registry.what} kind is registered")
        if len(classes) == 1:
            return handler.generate_schema(classes[0])
        union = Union[classes]  # type: ignore[valid-type]  # noqa: UP007 - built at run time from a tuple of classes
        return handler.generate_schema(Annotated[union, Field(discriminator="kind")])
