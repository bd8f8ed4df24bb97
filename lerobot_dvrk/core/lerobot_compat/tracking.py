"""lerobot-train's experiment tracker, and the arguments that keep a run off it, per LeRobot release.

Known without importing LeRobot (as `formats`), so that a shell script or a job description can ask for
the arguments without paying for torch. lerobot-train logs to Weights & Biases before LeRobot 0.7
(`--wandb.*`) and to Trackio from 0.7 on (`--trackio.*`; the `--wandb.*` options are gone). A run of
this project's tests, benchmarks and reproductions tracks nothing: no account, no Hub Space, no network.
"""

from __future__ import annotations

from packaging.version import Version

from lerobot_dvrk.core.lerobot_compat import LEROBOT_VERSION

TRACKIO_SINCE = Version("0.7")
"""The first LeRobot whose lerobot-train tracks runs with Trackio instead of Weights & Biases."""


def tracker_off_args(release: Version | str = LEROBOT_VERSION) -> tuple[str, ...]:
    """lerobot-train's arguments that turn its tracker off, for the lerobot-train of LeRobot `release`.

    Trackio (0.7 on) is on by default and syncs to a Hugging Face Space when logged in; disabled, it is
    not even imported. Weights & Biases (before 0.7) is off by default, and said so explicitly here.
    """
    if Version(str(release)) >= TRACKIO_SINCE:
        return ("--trackio.enable=false",)
    return ("--wandb.enable=false",)


TRACKER_OFF_ARGS: tuple[str, ...] = tracker_off_args()
"""`tracker_off_args` of the installed LeRobot."""


def main() -> None:
    """Print the installed release's arguments, one per line (for scripts/quickstart.sh)."""
    print("\n".join(TRACKER_OFF_ARGS))


if __name__ == "__main__":
    main()
