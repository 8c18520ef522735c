"""The optional batched form of a component: the base every interface of Fig. 2 derives from
(`Batchable`) and the base of every batched form (`BatchedForm`). The kinds' batched ABCs,
which name the interfaces, are in `opnav.core.batched`; these two sit below the interfaces.
"""

from __future__ import annotations

from abc import ABC
from collections.abc import Sequence
from typing import Any, ClassVar


class BatchedForm(ABC):  # noqa: B024 - the kinds' batched ABCs below it hold the abstract methods
    """The base of every batched form: the members it runs, one per robot."""

    exact: ClassVar[bool] = True
    """True when it gives the members' scalar numbers bit for bit (checked exactly)."""

    def __init__(self, members: Sequence[Any]) -> None:
        self.members = list(members)

    def begin_episode(self, ids: Any) -> None:
        """`begin_episode` of robots `ids` (after their reset): each one's member hears it. A
        form whose one member serves many robots (`LearningCore.robot_memory`) begins each
        robot's own memory instead."""
        for k in ids.tolist():
            self.members[k].begin_episode()


class Batchable:
    """The optional batched form of a component class (every interface of Fig. 2 has it)."""

    @classmethod
    def batched(cls, members: Sequence[Any]) -> BatchedForm | None:
        """The batched form running `members` (instances of this very class, one per robot),
        or None: this component has none, and runs one robot at a time. A subclass that
        changes a scalar method must override this too (to None, or its own form)."""
        return None

    @classmethod
    def unbatched(cls, members: Sequence[Any]) -> str | None:
        """The option that leaves `members` without a batched form where `batched` gives None
        (e.g. "world.drive = 'diff'"), for the one line that says so; None: none to name."""
        return None


def batched_form(members: Sequence[Any]) -> BatchedForm | None:
    """`batched(members)` of the members' class; None when they are of different classes."""
    cls = type(members[0])
    if any(type(m) is not cls for m in members):
        return None
    return cls.batched(members)
