"""The one place that imports LeRobot internals, for every supported LeRobot (>= 0.4.4, < 0.8).

LeRobot moves names between releases (0.6 split `lerobot.datasets.utils` and `lerobot_dataset` into
smaller modules, moved video encoding settings into `lerobot.configs.video` and the control utilities
into `lerobot.common`). The rest of the package imports LeRobot only through the modules below, each
resolving a name where the installed release keeps it, so supporting a new release means editing
this package alone (a test fails if any other package module imports `lerobot`).

Split by who needs what, so that importing the policy plugin never loads dataset-writing internals:

- `policies`: configs, feature types, processor steps and constants (the policy plugin, the env);
- `datasets`: reading, writing, aggregating and describing LeRobot datasets (the converter);
- `runtime`: plugin discovery, loading and stepping a trained policy, hooks into `lerobot-train`;
- `envs`: LeRobot's environment config and factory (the replay env and its tests);
- `formats` and `tracking`, which import nothing of LeRobot: what the installed release writes on disk
  (the converters write it themselves), and the lerobot-train arguments that keep its tracker off.
"""

from __future__ import annotations

from importlib.metadata import version

from packaging.version import Version

LEROBOT_VERSION = Version(version("lerobot"))
"""The installed LeRobot release."""

SUPPORTED_RANGE = ">=0.4.4,<0.8"
"""The LeRobot releases this package is tested with (pyproject.toml pins the same range)."""
