"""What goes wrong with a bag: one error naming the bag, the topic and the problem; all bad bags at once."""

from __future__ import annotations

from pathlib import Path

from lerobot_dvrk_conversion.bags.discover import bag_name
from lerobot_dvrk_conversion.errors import InputError


class BagError(InputError):
    """A bag that cannot be converted. `topic` is None for a problem of the whole bag (unreadable)."""

    def __init__(self, bag: str | Path, topic: str | None, problem: str):
        self.bag = str(bag)
        self.topic = topic
        self.problem = problem
        super().__init__(f"{self.bag}: {topic}: {problem}" if topic else f"{self.bag}: {problem}")

    def __reduce__(self):  # raised in worker processes: must survive pickling with its fields
        return type(self), (self.bag, self.topic, self.problem)

    @property
    def reason(self) -> str:
        """The topic and problem, without the bag."""
        return f"{self.topic}: {self.problem}" if self.topic else self.problem

    def relative_to(self, folder: Path) -> str:
        """The same message with the bag named relative to `folder` (for a card: no local path)."""
        return f"{bag_name(Path(self.bag), Path(folder))}: {self.reason}"


class BadBagsError(InputError):
    """Several bags failed: one error listing each bad bag with its topic and problem."""

    def __init__(self, folder: Path, errors: list[BagError], advice: str):
        self.folder = Path(folder)
        self.errors = sorted(errors, key=lambda e: e.bag)
        self.advice = advice
        lines = [f"  {error.relative_to(self.folder)}" for error in self.errors]
        super().__init__(f"{len(self.errors)} bad bag(s) in {self.folder} ({advice}):\n" + "\n".join(lines))

    def __reduce__(self):
        return type(self), (self.folder, self.errors, self.advice)


def describe_error(err: BaseException, bag: Path | None = None) -> str:
    """An exception raised inside rosbags as one line: its type and its message, with the bag's path
    (which rosbags' messages name) cut to the bag's name, so that a card or record holds no local path."""
    text = " ".join(str(err).split())
    if bag is not None:
        text = text.replace(str(Path(bag)), Path(bag).name)
    return f"{type(err).__name__}: {text}" if text else type(err).__name__
