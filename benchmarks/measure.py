"""What every benchmark prints beside its timings: the machine, its load, peak memory of a run.

The benchmarks run each measured variant in a child process (`run_child`), so its peak memory (the
proportional set size summed over the child and its own workers) is its own, not the accumulation of
everything measured before it in the parent. Sampling PSS is not free for the child: every read of its
smaps_rollup walks its page tables under its memory-map lock (stalling its page faults meanwhile) and
takes a core. Latency benchmarks therefore switch the sampler off and have the child report its own
peak resident set size (`own_peak_rss_gib`, a kernel counter that costs nothing to keep).
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RAW = REPO_ROOT.parent / "shared" / "dlfd" / "Data"


def real_raw_dir() -> Path | None:
    """The real trials ($DVRK_RAW_DIR or ../shared/dlfd/Data), None when absent."""
    candidate = Path(os.environ.get("DVRK_RAW_DIR", DEFAULT_RAW))
    return candidate if (candidate / "DatasetSize.csv").is_file() else None


def machine() -> str:
    cpu = next(
        (
            line.split(":", 1)[1].strip()
            for line in _read("/proc/cpuinfo").splitlines()
            if "model name" in line
        ),
        platform.processor() or "unknown CPU",
    )
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


def _read(path: str) -> str:
    try:
        return Path(path).read_text()
    except OSError:  # a process that just exited, or no /proc (not Linux)
        return ""


def _tree(pid: int) -> list[int]:
    pids, todo = [], [pid]
    while todo:
        p = todo.pop()
        pids.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            todo += [int(c) for c in _read(str(task / "children")).split()]
    return pids


def _pss_bytes(pid: int) -> int:
    for line in _read(f"/proc/{pid}/smaps_rollup").splitlines():
        if line.startswith("Pss:"):
            return int(line.split()[1]) * 1024
    return 0


class PeakMemory:
    """Samples the summed PSS of a process and all its descendants until stopped."""

    def __init__(self, pid: int, interval_s: float = 0.1):
        self.pid, self.interval_s, self.peak_bytes = pid, interval_s, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.is_set():
            total = sum(_pss_bytes(p) for p in _tree(self.pid))
            self.peak_bytes = max(self.peak_bytes, total)
            self._stop.wait(self.interval_s)

    def __enter__(self) -> PeakMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def run_process(
    command: list[str], timeout_s: float | None = None, with_stderr: bool = False, sample_memory: bool = True
) -> tuple[str, float | None]:
    """Run `command` from the repo root; returns its stdout (and stderr if `with_stderr`, else that
    passes through) and its peak memory in GiB (PSS summed over it and its descendants), None when
    not `sample_memory`."""
    stderr = subprocess.STDOUT if with_stderr else None
    proc = subprocess.Popen(
        command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=stderr, text=True, env=os.environ.copy()
    )
    if sample_memory:
        with PeakMemory(proc.pid) as memory:
            out, _ = proc.communicate(timeout=timeout_s)
        peak = memory.peak_bytes / 2**30
    else:
        out, _ = proc.communicate(timeout=timeout_s)
        peak = None
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark step {command} failed with exit code {proc.returncode}")
    return out, peak


def run_child(
    args: list[str], timeout_s: float | None = None, sample_memory: bool = True
) -> tuple[dict, float | None]:
    """Run `python <args>`; returns the JSON its last stdout line holds, and its peak memory in GiB
    (None when not `sample_memory`)."""
    out, peak = run_process([sys.executable, *args], timeout_s, sample_memory=sample_memory)
    return json.loads(out.strip().splitlines()[-1]), peak


def own_peak_rss_gib() -> float:
    """Peak resident set size of this process so far (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def emit(result: dict) -> None:
    """A child's result: one JSON line, the last thing it prints."""
    print(json.dumps(result), flush=True)


def timed(fn, *args, **kwargs) -> tuple[float, object]:
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return time.perf_counter() - start, value
