"""Bag conversion speed: `convert_bags` (bag -> dataset) beside the encode-only floor for the same frames.

    .venv/bin/python benchmarks/bench_bags.py                           # 4 real trials as bags, mcap
    .venv/bin/python benchmarks/bench_bags.py --formats ros1,sqlite3,mcap --images raw --codecs h264

The trials (real ones when present, synthetic otherwise) are first recorded as a dVRK would publish
them (tests/helpers/bags.py: kinematics at 100 Hz, six cameras at 25 Hz, JPEG or raw images), one bag
per trial, in each format asked for. Then, per format and codec, in one run:
  (a) converter  `convert_bags`: both checking passes over the bags (topics, then every message), the
                 writer's per-camera encoding in worker processes that read the bags themselves, the
                 assembly and its validation (frames counted from packets);
  (b) floor      only the encoding of the output frames: every frame of every camera of every episode
                 decoded from the bags beforehand (by the converter's own frame sources), then encoded
                 with the same settings on the same number of worker processes, one job per (bag,
                 camera), longest first; nothing else is timed.
Each variant runs in its own child process (peak memory = PSS summed over it and its workers); the
variants of a repetition run back to back, in an order rotated between repetitions.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from measure import REPO_ROOT, emit, load, machine, real_raw_dir, run_child

sys.path.insert(0, str(REPO_ROOT / "tests"))  # the bag-writing helper the tests use

VARIANTS = ("converter", "floor")
TARGET = 1.3
_FLOOR_FRAMES: dict = {}  # (episode, camera) -> decoded frames, inherited by the forked floor workers


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--raw-dir", type=Path, help="d-lfd Data/ folder (default: the shared real trials)")
    parser.add_argument("--trials", default="1-4", help="trials to record as bags, e.g. 1-4")
    parser.add_argument("--formats", default="mcap", help="comma-separated: ros1, sqlite3, mcap")
    parser.add_argument("--images", choices=("jpeg", "raw"), default="jpeg", help="CompressedImage or Image")
    parser.add_argument("--codecs", default="libsvtav1", help="comma-separated vcodecs")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="converter/floor workers")
    parser.add_argument("--repeats", type=int, default=1, help="interleaved repetitions of every variant")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--bags", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return _child(args)

    work = Path(tempfile.mkdtemp(prefix="bench_bags_"))
    try:
        raw = args.raw_dir or real_raw_dir()
        trials = _parse_trials(args.trials)
        if raw is None:
            from lerobot_dvrk_conversion.synth import write_synthetic_release

            print("real trials not found (set DVRK_RAW_DIR): using synthetic trials instead")
            raw = write_synthetic_release(work / "synthetic" / "Data", trials=trials, seed=0)
        print(f"machine: {machine()}")
        print(
            f"trials {args.trials} of {raw} recorded as bags ({args.images} images), {args.workers} workers, "
            f"{args.repeats} repetition(s)"
        )
        for fmt in args.formats.split(","):
            started = time.perf_counter()
            bags = _record_bags(raw, trials, fmt, args.images == "jpeg", work / f"bags-{fmt}")
            size = sum(p.stat().st_size for p in bags.rglob("*") if p.is_file()) / 1e6
            took = time.perf_counter() - started
            print(f"\n{fmt}: {len(trials)} bags, {size:.0f} MB, written in {took:.1f} s")
            for codec in args.codecs.split(","):
                _compare(bags, args, codec, work, fmt)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _parse_trials(text: str) -> list[int]:
    from lerobot_dvrk.core.trials import parse_trials

    return parse_trials(text)


def _record_bags(raw: Path, trials: list[int], fmt: str, compressed: bool, folder: Path) -> Path:
    from helpers.bags import bag_path, trial_recording, write_bag

    folder.mkdir(parents=True)
    for trial in trials:
        recording = trial_recording(raw, trial, compressed=compressed)
        write_bag(bag_path(folder, f"trial-{trial:02d}", fmt), fmt, recording.bag_streams())
    return folder


def _compare(bags: Path, args, codec: str, work: Path, fmt: str) -> None:
    runs: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    for rep in range(args.repeats):
        order = VARIANTS[rep % len(VARIANTS) :] + VARIANTS[: rep % len(VARIANTS)]
        for variant in order:
            before = load()
            out = work / f"{variant}-{fmt}-{codec}-{rep}"
            child = [__file__, "--child", variant, "--bags", str(bags), "--out", str(out)]
            child += ["--codecs", codec, "--workers", str(args.workers)]
            result, peak_gib = run_child(child)
            shutil.rmtree(out, ignore_errors=True)
            result.update(peak_gib=peak_gib, load_before=before, load_after=load())
            runs[variant].append(result)
            print(f"  [{fmt} {codec} rep {rep + 1}] {variant}: {json.dumps(result)}", flush=True)
    frames = runs["floor"][0]["frames"]
    best = {variant: min(r["wall_s"] for r in results) for variant, results in runs.items()}
    print(f"  {fmt}, {codec}: {frames} output frames (best of the repetitions; ratios between best times)")
    cpu = {variant: min(r["cpu_s"] for r in results) for variant, results in runs.items()}
    print(f"    {'variant':<30}{'wall s':>9}{'frames/s':>10}{'CPU s':>9}{'peak GiB':>10}")
    for variant, wall in best.items():
        peak = max(r["peak_gib"] for r in runs[variant])
        print(f"    {variant:<30}{wall:>9.1f}{frames / wall:>10.0f}{cpu[variant]:>9.1f}{peak:>10.2f}")
    checking = min(r["check_s"] for r in runs["converter"])
    print(f"    {'converter: checking passes':<30}{checking:>9.1f}")
    print(
        f"    converter / floor: {best['converter'] / best['floor']:.2f}x wall (target <= {TARGET}), "
        f"{cpu['converter'] / cpu['floor']:.2f}x CPU"
    )


# --- children: one variant each, result as a JSON line -------------------------------------------------


def _child(args) -> int:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1's banner, once per encoder
    run = {"converter": _run_converter, "floor": _run_floor}[args.child]
    emit(run(args.bags, args.codecs, args.workers, args.out))
    return 0


def _run_converter(bags: Path, codec: str, workers: int, out: Path) -> dict:
    from lerobot_dvrk_conversion.bags import convert

    checking = {"s": 0.0}
    check_bags = convert.check_bags

    def timed_check(*a, **k):  # instrumentation only: the converter runs unchanged
        start = time.perf_counter()
        try:
            return check_bags(*a, **k)
        finally:
            checking["s"] += time.perf_counter() - start

    convert.check_bags = timed_check
    cpu_before = _cpu_s()
    start = time.perf_counter()
    report = convert.convert_bags(bags, "bench/bags", out, workers=workers, vcodec=codec)
    wall = time.perf_counter() - start
    cpu = _cpu_s() - cpu_before
    info = json.loads((out / "meta" / "info.json").read_text())
    cameras = sum(1 for ft in info["features"].values() if ft["dtype"] == "video")
    frames = info["total_frames"] * cameras
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "check_s": checking["s"],
        "frames": frames,
        "bags": len(report.bags),
    }


def _run_floor(bags: Path, codec: str, workers: int, out: Path) -> dict:
    from lerobot_dvrk_conversion.bags.convert import check_bags
    from lerobot_dvrk_conversion.bags.inspection import episode_source
    from lerobot_dvrk_conversion.bags.settings import BagSettings

    settings = BagSettings()
    checked = check_bags(bags.resolve(), settings, workers)
    for index, inspected in enumerate(checked.inspected):
        episode = episode_source(inspected, settings, checked.streams)
        for camera, source in episode.cameras.items():
            _FLOOR_FRAMES[(index, camera)] = list(source.frames())
    out.mkdir(parents=True)
    jobs = sorted(_FLOOR_FRAMES, key=lambda job: -len(_FLOOR_FRAMES[job]))  # longest first
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        list(pool.map(_warm_up, range(workers)))  # workers forked and imported before the clock starts
        start = time.perf_counter()
        cpu = sum(pool.map(_encode_job, jobs, [codec] * len(jobs), [out] * len(jobs)))
        wall = time.perf_counter() - start
    return {"wall_s": wall, "cpu_s": cpu, "frames": sum(len(f) for f in _FLOOR_FRAMES.values())}


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (the writer's pool workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _warm_up(_: int) -> None:
    from lerobot_dvrk_conversion.video_io import VideoWriter  # noqa: F401  (imported before the clock)

    time.sleep(0.2)  # keeps one worker from taking every warm-up task


def _encode_job(job: tuple[int, str], codec: str, out: Path) -> float:
    """Encode one camera of one episode; returns the CPU seconds this worker spent on it."""
    from lerobot_dvrk.core.schema import FPS, VIDEO_HEIGHT, VIDEO_WIDTH
    from lerobot_dvrk_conversion.video_io import VideoWriter

    start = time.process_time()
    episode, camera = job
    with VideoWriter(out / f"{episode}-{camera}.mp4", VIDEO_WIDTH, VIDEO_HEIGHT, FPS, codec) as writer:
        for frame in _FLOOR_FRAMES[job]:
            writer.write_frame(frame)
    return time.process_time() - start


if __name__ == "__main__":
    sys.exit(main())
