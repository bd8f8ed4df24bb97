"""Conversion speed: `lerobot-dvrk convert` vs the encode-only floor vs LeRobot's own recording path,
and how fast the command answers.

    .venv/bin/python benchmarks/bench_conversion.py                    # 4 real trials, libsvtav1
    .venv/bin/python benchmarks/bench_conversion.py --trials 1-30 --variants converter,floor --repeats 2

On the same trials and codec settings (LeRobot's: g=2, crf=30, SVT-AV1 preset 12), in one run:
  (a) converter  the `lerobot-dvrk convert` command as a user runs it, timed from outside its process:
                 interpreter start-up and imports, the checks of every trial, the encoding (every camera
                 of every trial a job of a worker pool), the assembly and the validation;
  (b) plain      LeRobot's documented path in a process of its own: `LeRobotDataset.create`
                 (lerobot-record's image writer: 4 threads a camera), `add_frame` per sample (PNG files),
                 `save_episode` per trial (its default: a process per camera), `finalize`. Timed from
                 outside its process too (`plain`), and inside it from the first `add_frame` on
                 (`plain, recording only`: without its imports and the reading of the inputs);
  (c) floor      only the encoding of the output frames: every synced frame decoded beforehand, then
                 encoded with (a)'s settings by the same number of worker processes, started and warmed
                 before the clock, one job per (trial, camera), longest first.
Then the answers that do not encode: the command on the same trials with one Data.mat cut short (it
must fail, naming the trial and file), and `--help` / `--version`.

The variants of a repetition run back to back, in an order rotated between repetitions; the ratios are
between the best times of one run. Peak memory is the largest resident set of any process of a
variant. Without the real trials the benchmark falls back to synthetic ones (printed).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from measure import emit, load, machine, real_raw_dir

FULL_RELEASE_FRAMES = 9901 * 6
"""Output frames of the full 60-trial release: 9,901 robot samples (DatasetSize.csv), six cameras."""

VARIANTS = ("converter", "plain", "floor")
LEROBOT_DVRK = Path(sys.executable).with_name("lerobot-dvrk")
_FLOOR_FRAMES: dict = {}  # (trial, camera) -> synced frames, inherited by the forked floor workers


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("--raw-dir", type=Path, help="d-lfd Data/ folder (default: the shared real trials)")
    parser.add_argument("--trials", default="1-4", help="trials to convert, e.g. 1-4 or 1,5,9")
    parser.add_argument("--codecs", default="libsvtav1", help="comma-separated vcodecs (libsvtav1, h264)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="converter/floor workers")
    parser.add_argument("--repeats", type=int, default=1, help="interleaved repetitions of every variant")
    parser.add_argument("--variants", default=",".join(VARIANTS), help="subset of converter,plain,floor")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return _child(args)

    work = Path(tempfile.mkdtemp(prefix="bench_conversion_"))
    try:
        raw = args.raw_dir or real_raw_dir()
        if raw is None:
            from lerobot_dvrk_conversion.synth import write_synthetic_release

            raw = work / "synthetic" / "Data"
            print("real trials not found (set DVRK_RAW_DIR): using synthetic trials instead")
            write_synthetic_release(raw, trials=_parse_trials(args.trials), seed=0)
        print(f"machine: {machine()}")
        print(f"trials {args.trials} from {raw}, {args.workers} workers, {args.repeats} repetition(s)")
        variants = args.variants.split(",")
        for codec in args.codecs.split(","):
            _compare(raw, args, codec, variants, work)
        _answers(raw, args, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _compare(raw: Path, args, codec: str, variants: list[str], work: Path) -> None:
    runs: dict[str, list[dict]] = {v: [] for v in variants}
    for rep in range(args.repeats):
        order = variants[rep % len(variants) :] + variants[: rep % len(variants)]
        for variant in order:
            before = load()
            out = work / f"{variant}-{codec}-{rep}"
            result = _run_variant(variant, raw, args, codec, out)
            shutil.rmtree(out, ignore_errors=True)
            result.update(load_before=before, load_after=load())
            runs[variant].append(result)
            print(f"  [{codec} rep {rep + 1}] {variant}: {json.dumps(result)}", flush=True)
    _summarise(codec, runs)


def _run_variant(variant: str, raw: Path, args, codec: str, out: Path) -> dict:
    if variant == "converter":
        command = [str(LEROBOT_DVRK), "--quiet", "convert", "--raw-dir", str(raw), "--trials", args.trials]
        command += ["--repo-id", "bench/converter", "--root", str(out), "--vcodec", codec]
        command += ["--workers", str(args.workers)]
        wall, peak, _ = _timed_process(command)
        return {"wall_s": wall, "frames": _frames(out), "peak_gib": peak}
    child = [sys.executable, __file__, "--child", variant, "--out", str(out), "--raw-dir", str(raw)]
    child += ["--trials", args.trials, "--codecs", codec, "--workers", str(args.workers)]
    wall, peak, stdout = _timed_process(child)
    result = json.loads(stdout.strip().splitlines()[-1])
    if variant == "plain":
        result["process_s"] = wall
    return {**result, "peak_gib": peak}


def _timed_process(command: list[str], expect_ok: bool = True) -> tuple[float, float, str]:
    """Wall time of a whole process, its tree's largest resident set (GiB) and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if expect_ok and done.returncode != 0:
        raise RuntimeError(f"{command} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    peak = max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 2**20
    return wall, peak, done.stdout if expect_ok else done.stderr


def _best(results: list[dict], key: str = "wall_s") -> float:
    return min(r[key] for r in results)


def _summarise(codec: str, runs: dict[str, list[dict]]) -> None:
    frames = next(iter(runs.values()))[0]["frames"]
    print(f"\n{codec}: {frames} output frames (best of the repetitions; ratios between best times)")
    print(f"  {'variant':<28}{'wall s':>9}{'frames/s':>10}{'peak GiB':>10}")
    walls: dict[str, float] = {}
    for variant, results in runs.items():
        peak = max(r["peak_gib"] for r in results)
        rows = [(variant, _best(results))]
        if variant == "plain":
            rows = [("plain", _best(results, "process_s")), ("plain, recording only", _best(results))]
        for name, wall in rows:
            walls[name] = wall
            print(f"  {name:<28}{wall:>9.1f}{frames / wall:>10.0f}{peak:>10.2f}")
    if "converter" in walls:
        if "plain" in walls:
            print(f"  plain / converter: {walls['plain'] / walls['converter']:.2f}x (target >= 2.5)")
            recording = walls["plain, recording only"] / walls["converter"]
            print(f"  plain (recording only) / converter: {recording:.2f}x")
        if "floor" in walls:
            print(f"  converter / floor: {walls['converter'] / walls['floor']:.2f}x (target <= 1.1)")
        rate = frames / walls["converter"]
        print(f"  60-trial estimate ({rate:.0f} frames/s): {FULL_RELEASE_FRAMES / rate / 60:.1f} min")


def _answers(raw: Path, args, work: Path) -> None:
    """How fast the command answers without encoding: a bad trial, --help, --version."""
    bad = work / "bad" / "Data"  # the same release, linked, with one trial's robot log cut short
    bad.mkdir(parents=True)
    trials = _parse_trials(args.trials)
    for entry in raw.iterdir():
        if entry.is_file():
            (bad / entry.name).symlink_to(entry)
        elif entry.name.isdigit() and int(entry.name) in trials:
            (bad / entry.name).mkdir()
            for file in entry.iterdir():
                (bad / entry.name / file.name).symlink_to(file)
    victim = bad / str(trials[len(trials) // 2]) / "Data.mat"
    data = victim.resolve().read_bytes()
    victim.unlink()
    victim.write_bytes(data[: len(data) // 3])
    command = [str(LEROBOT_DVRK), "--quiet", "convert", "--raw-dir", str(bad), "--trials", args.trials]
    command += ["--repo-id", "bench/bad", "--root", str(work / "bad-out"), "--vcodec", "h264"]
    walls = []
    for _ in range(3):
        wall, _, stderr = _timed_process(command, expect_ok=False)
        walls.append(wall)
    print(f"\nanswers without encoding (best of 3; {load()}):")
    print(f"  bad trial: {min(walls):.2f} s (target <= 3): {stderr.strip().splitlines()[-1][:150]}")
    for flags in (["--version"], ["--help"], ["convert", "--help"]):
        best = min(_timed_process([str(LEROBOT_DVRK), *flags])[0] for _ in range(3))
        print(f"  lerobot-dvrk {' '.join(flags)}: {best:.2f} s (target < 1)")


def _frames(root: Path) -> int:
    info = json.loads((root / "meta" / "info.json").read_text())
    videos = sum(1 for ft in info["features"].values() if ft["dtype"] == "video")
    return info["total_frames"] * videos


# --- children: one variant each, result as a JSON line -------------------------------------------------


def _child(args) -> int:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1's banner, once per encoder (LeRobot's encoder too)
    trials = _parse_trials(args.trials)
    codec = args.codecs
    run = {
        "plain": lambda: _run_plain(args.raw_dir, trials, codec, args.out),
        "floor": lambda: _run_floor(args.raw_dir, trials, codec, args.workers, args.out),
    }[args.child]
    emit(run())
    return 0


def _parse_trials(text: str) -> list[int]:
    from lerobot_dvrk.core.trials import parse_trials

    return parse_trials(text)


def _episodes(raw: Path, trials: list[int]):
    """The synced episodes (robot log + frame picks) of `trials`, as the converter builds them."""
    from lerobot_dvrk.core.schema import extra_target_rows_for
    from lerobot_dvrk_conversion.calibration import read_calibration
    from lerobot_dvrk_conversion.episode import inspect_trial, synced_episode
    from lerobot_dvrk_conversion.raw_layout import TrialFiles, read_dataset_size, read_start_offsets

    offsets, sizes, calibration = read_start_offsets(raw), read_dataset_size(raw), read_calibration(raw)
    inspected = [
        inspect_trial(TrialFiles(trial, raw / str(trial)), offsets[trial], sizes.get(trial))
        for trial in trials
    ]
    extra_rows = extra_target_rows_for(max(t.log.max_extra_target_rows for t in inspected))
    return [synced_episode(raw_trial, calibration, extra_rows) for raw_trial in inspected], extra_rows


def _run_plain(raw: Path, trials: list[int], codec: str, out: Path) -> dict:
    from lerobot_dvrk.core.lerobot_compat.datasets import create_recording_dataset, finish_recording
    from lerobot_dvrk.core.schema import CAMERAS, FPS, ROBOT_TYPE, TASK, dataset_features, image_key

    episodes, extra_rows = _episodes(raw, trials)
    start = time.perf_counter()
    dataset = create_recording_dataset(
        "bench/plain",
        fps=FPS,
        features=dataset_features(extra_rows),
        root=out,
        robot_type=ROBOT_TYPE,
        image_writer_threads=4 * len(CAMERAS),
        vcodec=codec,
    )
    for episode in episodes:
        streams = [episode.cameras[camera].frames() for camera in CAMERAS]
        for k, frames in enumerate(zip(*streams, strict=True)):
            sample = {
                image_key(c): f.to_ndarray(format="rgb24") for c, f in zip(CAMERAS, frames, strict=True)
            }
            sample.update({key: vector[k] for key, vector in episode.vectors.items()})
            dataset.add_frame({**sample, "task": TASK})
        dataset.save_episode()
    finish_recording(dataset)
    return {"wall_s": time.perf_counter() - start, "frames": _frames(out)}


def _run_floor(raw: Path, trials: list[int], codec: str, workers: int, out: Path) -> dict:
    from lerobot_dvrk.core.schema import CAMERAS

    episodes, _ = _episodes(raw, trials)
    for trial, episode in zip(trials, episodes, strict=True):
        for camera in CAMERAS:
            _FLOOR_FRAMES[(trial, camera)] = list(episode.cameras[camera].frames())
    out.mkdir(parents=True)
    jobs = sorted(_FLOOR_FRAMES, key=lambda job: -len(_FLOOR_FRAMES[job]))  # longest first
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        list(pool.map(_warm_up, range(workers)))  # workers forked and imported before the clock starts
        start = time.perf_counter()
        list(pool.map(_encode_job, jobs, [codec] * len(jobs), [out] * len(jobs)))
        wall = time.perf_counter() - start
    return {"wall_s": wall, "frames": sum(len(f) for f in _FLOOR_FRAMES.values())}


def _warm_up(_: int) -> None:
    time.sleep(0.2)  # keeps one worker from taking every warm-up task


def _encode_job(job: tuple[int, str], codec: str, out: Path) -> None:
    from lerobot_dvrk.core.schema import FPS, VIDEO_HEIGHT, VIDEO_WIDTH
    from lerobot_dvrk_conversion.video_io import VideoWriter

    trial, camera = job
    with VideoWriter(out / f"{trial}-{camera}.mp4", VIDEO_WIDTH, VIDEO_HEIGHT, FPS, codec) as writer:
        for frame in _FLOOR_FRAMES[job]:
            writer.write_frame(frame)


if __name__ == "__main__":
    sys.exit(main())
