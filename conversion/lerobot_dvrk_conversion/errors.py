"""The converter's errors a user can act on: bad raw input (naming the trial and the file), a failed push."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Input that cannot be converted, whatever its kind (a raw trial, a bag): the message names the
    file and the problem. The dataset writer reports an episode that fails with one."""


class RawDataError(InputError):
    """Raw input that cannot be converted. `trial` is None for release-level files (calibration)."""

    def __init__(self, trial: int | None, file: str | Path, problem: str):
        self.trial = trial
        self.file = str(file)
        self.problem = problem
        where = f"trial {trial}: " if trial is not None else ""
        super().__init__(f"{where}{self.file}: {problem}")

    def __reduce__(self):  # raised in worker processes: must survive pickling with its fields
        return type(self), (self.trial, self.file, self.problem)

    def relative_to(self, raw_dir: Path) -> str:
        """The problem with the file named relative to the raw folder (for a card: no local path)."""
        path = Path(self.file)
        shown = path.relative_to(raw_dir) if path.is_relative_to(raw_dir) else Path(path.name)
        return f"{shown.as_posix()}: {self.problem}"


class BadTrialsError(RawDataError):
    """Several trials failed: one error listing each, every trial with its file and problem."""

    def __init__(self, raw_dir: Path, errors: dict[int, RawDataError], advice: str):
        self.errors = dict(sorted(errors.items()))
        lines = [f"  trial {trial}: {error.relative_to(raw_dir)}" for trial, error in self.errors.items()]
        summary = f"{len(self.errors)} bad trial(s) in {raw_dir} ({advice}):\n" + "\n".join(lines)
        super().__init__(None, raw_dir, summary)

    def __reduce__(self):  # never crosses a process boundary, but keep pickling honest
        return type(self), (Path(self.file), self.errors, "")


class HubPushError(RuntimeError):
    """A push failed; the message names the dataset, the repo, the endpoint and the failed step."""
