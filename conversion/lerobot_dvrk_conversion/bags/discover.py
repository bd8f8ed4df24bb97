"""Which bags a folder holds: one ROS 1 `.bag` file, one ROS 2 bag folder, or one bare `.db3`/`.mcap`
file is one bag (one episode). Folders are searched recursively; names starting with a dot are skipped
(the converter's own work folders among them)."""

from __future__ import annotations

from pathlib import Path

ROS2_METADATA = "metadata.yaml"
ROS1_SUFFIX = ".bag"
ROS2_SUFFIXES = (".db3", ".mcap")


def is_bag(path: Path) -> bool:
    if path.is_dir():
        return (path / ROS2_METADATA).is_file()
    return path.suffix in (ROS1_SUFFIX, *ROS2_SUFFIXES)


def find_bags(folder: Path) -> list[Path]:
    """Every bag under `folder` (or `folder` itself if it is one), sorted by path."""
    folder = Path(folder)
    if is_bag(folder):
        return [folder]
    found: list[Path] = []
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if is_bag(entry):
            found.append(entry)
        elif entry.is_dir():
            found.extend(find_bags(entry))
    return found


def bag_format(path: Path) -> str:
    """ "ros1", "ros2 sqlite3" or "ros2 mcap" (a ROS 2 folder by the files it holds)."""
    if path.suffix == ROS1_SUFFIX:
        return "ros1"
    files = [path] if path.is_file() else sorted(path.iterdir())
    for suffix, name in ((".mcap", "ros2 mcap"), (".db3", "ros2 sqlite3")):
        if any(suffix in f.suffixes for f in files):
            return name
    return "ros2"


def bag_files(path: Path) -> list[Path]:
    """The files a bag consists of (itself, or a ROS 2 folder's files)."""
    return [path] if path.is_file() else sorted(p for p in path.iterdir() if p.is_file())


def bag_name(path: Path, folder: Path) -> str:
    """The bag named relative to the folder of bags (its file name when given on its own)."""
    path, folder = Path(path), Path(folder)
    if path == folder or not path.is_relative_to(folder):
        return path.name
    return path.relative_to(folder).as_posix()
