"""`lerobot-dvrk convert-bags`: a folder of dVRK ROS 1 / ROS 2 bags -> one LeRobot v3.0 dataset
(lerobot_dvrk_conversion.bags.convert), one episode per bag, with the converted release's features.

Before any bag is read it checks what is cheap to check: the folder, the output path, the codec and the
topic map (preset, mapping file, `--topic` and `--camera` overrides, type definitions).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from lerobot_dvrk.cli.arguments import existing_dir, existing_file, output_root, positive_float, positive_int
from lerobot_dvrk.cli.errors import CliError, UsageError
from lerobot_dvrk.core.progress import summary
from lerobot_dvrk.core.schema import CAMERAS, FPS

CODECS = "libsvtav1 or h264"


def assignment(text: str) -> tuple[str, str]:
    """NAME=TOPIC (an empty TOPIC removes the stream)."""
    name, sep, topic = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=TOPIC, got {text!r}")
    return name.strip(), topic.strip()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "Streams: arm2.measured_cp, arm2.setpoint_cp, arm2.servo_cp, arm2.measured_js, the same for "
        f"arm1, and one camera per name ({', '.join(CAMERAS)}). Topic names: preset dvrk2 (CRTK: "
        "/PSM2/measured_cp, ...) or dvrk1 (/PSM2/position_cartesian_current, ...); cameras "
        "/<pair>/<side>/image_raw (or its /compressed). See docs/bags.md."
    )
    parser.add_argument(
        "--bags", type=Path, required=True, help="a folder of bags (searched recursively), or one bag"
    )
    parser.add_argument("--repo-id", required=True, help="e.g. <org>/dvrk_lab_recordings")
    parser.add_argument("--root", type=Path, help="output folder (default: $HF_LEROBOT_HOME/<repo-id>)")
    parser.add_argument(
        "--preset", choices=("dvrk2", "dvrk1"), help="topic names of dVRK 2.x (default) or 1.x"
    )
    parser.add_argument(
        "--arm2-namespace", metavar="NS", help="arm 2's namespace, the controlled PSM (default /PSM2)"
    )
    parser.add_argument("--arm1-namespace", metavar="NS", help="arm 1's namespace (default /PSM1)")
    parser.add_argument(
        "--topic",
        type=assignment,
        action="append",
        default=[],
        metavar="STREAM=TOPIC",
        help="map an arm stream",
    )
    parser.add_argument(
        "--camera", type=assignment, action="append", default=[], metavar="CAMERA=TOPIC", help="map a camera"
    )
    parser.add_argument("--mapping", type=existing_file, help="a TOML topic map (docs/bags.md)")
    parser.add_argument(
        "--fps", type=positive_int, default=FPS, help=f"frame grid rate (default {FPS}, the release's)"
    )
    parser.add_argument(
        "--max-age",
        type=positive_float,
        metavar="SECONDS",
        help="oldest a held sample may be at a frame's time (default 0.1)",
    )
    parser.add_argument("--reference-camera", choices=CAMERAS, help="the camera that anchors the frame grid")
    parser.add_argument("--resize", action="store_true", help="scale frames of another size to 310x244")
    parser.add_argument(
        "--typestore", help="standard types for bags without definitions (default ros2_humble)"
    )
    parser.add_argument(
        "--msg-dir",
        type=existing_dir,
        action="append",
        default=[],
        help="folder of <package>/msg/*.msg definitions",
    )
    parser.add_argument("--workers", type=positive_int, help="parallel bags and videos (default: all cores)")
    parser.add_argument("--vcodec", default="libsvtav1", help=f"{CODECS} (libsvtav1 is LeRobot's default)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --root")
    parser.add_argument("--skip-bad", action="store_true", help="convert the good bags, list the bad ones")
    parser.add_argument("--resume", action="store_true", help="reuse videos finished by an interrupted run")
    parser.add_argument("--push-to-hub", action="store_true", help="push the result to the Hub afterwards")


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    if not args.bags.exists():
        raise UsageError(f"--bags {args.bags}: no such folder or bag")
    root = output_root(args.root, args.repo_id, args.overwrite)
    settings = _settings(args)

    from lerobot_dvrk.core.lerobot_compat.formats import encoder_options
    from lerobot_dvrk_conversion.bags.convert import BagSettingsError, convert_bags
    from lerobot_dvrk_conversion.bags.errors import BadBagsError
    from lerobot_dvrk_conversion.errors import InputError

    try:
        encoder_options(args.vcodec)
    except ValueError as err:
        raise UsageError(f"unknown --vcodec {args.vcodec!r}: use {CODECS}") from err
    logging.basicConfig(level=logging.WARNING)
    try:
        report = convert_bags(
            args.bags,
            args.repo_id,
            root,
            settings,
            workers=args.workers,
            vcodec=args.vcodec,
            overwrite=args.overwrite,
            skip_bad=args.skip_bad,
            resume=args.resume,
        )
    except BagSettingsError as err:
        raise UsageError(str(err)) from err
    except (BadBagsError, InputError) as err:  # each names its bag, topic and problem: print them whole
        raise CliError(str(err)) from err
    for bag, reason in report.skipped.items():
        print(f"lerobot-dvrk convert-bags: skipped bag {bag}: {reason}", file=sys.stderr)
    notes = [
        f"{n} {what}" for n, what in ((len(report.reused), "reused"), (len(report.skipped), "skipped")) if n
    ]
    cameras = len(report.streams.cameras)
    bags = f"{len(report.bags)} bag" + ("s" if len(report.bags) != 1 else "")
    done = f"converted {bags}, {report.frames} frames, {cameras} cameras" + (
        f" ({', '.join(notes)})" if notes else ""
    )
    print(summary(done, started, report.root))
    if args.push_to_hub:
        from lerobot_dvrk.cli.push import push

        push(report.root, args.repo_id)
    return 0


def _settings(args: argparse.Namespace):
    """The bag settings of the command line; a mistake in the topic map or types is a usage error."""
    from lerobot_dvrk_conversion.bags.bag_reader import (
        DEFAULT_STORE,
        TypeDefinitionError,
        TypeSettings,
        fallback_store,
    )
    from lerobot_dvrk_conversion.bags.settings import DEFAULT_MAX_AGE_S, BagSettings
    from lerobot_dvrk_conversion.bags.topic_map import TopicMapError, build_topic_map

    overrides = dict(args.topic)
    overrides.update({f"camera.{camera}": topic for camera, topic in args.camera})
    namespaces = {arm: ns for arm, ns in (("arm1", args.arm1_namespace), ("arm2", args.arm2_namespace)) if ns}
    try:
        topics = build_topic_map(args.preset, namespaces, args.mapping, overrides)
        types = TypeSettings(args.typestore or DEFAULT_STORE, tuple(args.msg_dir))
        fallback_store(types)
    except (TopicMapError, TypeDefinitionError) as err:
        raise UsageError(str(err)) from err
    return BagSettings(
        topics=topics,
        types=types,
        fps=args.fps,
        max_age_s=args.max_age or DEFAULT_MAX_AGE_S,
        reference_camera=args.reference_camera,
        resize=args.resize,
    )
