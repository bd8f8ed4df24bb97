"""The simulated dVRK recorded through rclpy into an mcap bag, converted back to its trial.

The sim (`lerobot-dvrk sim`, a subprocess on a DDS domain of its own) serves trial 1 of the synthetic
conversion; a driver answers each new camera frame with the MTM's pose (the trial's command for that
sample) as `/PSM2/servo_cp`, 15 ms after the frame so that the answer always falls after the frame's
grid time, and a recorder keeps every topic as it arrives. The bag's dataset then holds the trial's
samples in order, none skipped: arm 1, its setpoints, the commands and the frames of the trial; arm 2's
measured pose is the sim's model of the recorded arm, so it is compared loosely.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers.conversion_checks import frames, psnr
from helpers.ros import requires_ros, running_sim

from lerobot_dvrk.core.lerobot_compat import formats
from lerobot_dvrk.core.schema import ACTION, ARM1_POSE, ARM1_SETPOINT, SETPOINT, STATE, image_key
from lerobot_dvrk_conversion.bags.convert import convert_bags
from lerobot_dvrk_conversion.bags.settings import BagSettings

pytestmark = [pytest.mark.slow, requires_ros]

POSE = "geometry_msgs/msg/PoseStamped"
SERVO = "/PSM2/servo_cp"
RECORDED_CAMERAS = ("p1_left", "p3_right")
"""Two of the six: the recorder (Python callbacks on a two-core machine) keeps up with every message."""
TOPICS = {
    **{f"/{arm}/{q}": POSE for arm in ("PSM1", "PSM2") for q in ("measured_cp", "setpoint_cp")},
    **{f"/{arm}/measured_js": "sensor_msgs/msg/JointState" for arm in ("PSM1", "PSM2")},
    SERVO: POSE,
    **{f"/{c.split('_')[0]}/{c.split('_')[1]}/image_raw": "sensor_msgs/msg/Image" for c in RECORDED_CAMERAS},
}
ANSWER_AFTER_S = 0.015
PERIOD_S = 0.04
MAX_AGE_S = 0.5


class Driver:
    """Sends the MTM's pose as servo_cp once per new frame of the reference camera, `count` times, at
    most once a frame period (the sim shows the next sample as soon as it is answered: answering at the
    grid's rate keeps its camera at 25 Hz)."""

    def __init__(self, session, count: int):
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image

        qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        self.session, self.count, self.sent = session, count, 0
        self.frame_stamp, self.mtm = None, None
        self.publisher = session.node.create_publisher(PoseStamped, SERVO, qos)
        self._subs = [
            session.node.create_subscription(Image, "/p1/left/image_raw", self._frame, qos),
            session.node.create_subscription(PoseStamped, "/MTMR/measured_cp", self._mtm, qos),
        ]
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _frame(self, message) -> None:
        self.frame_stamp = (message.header.stamp.sec, message.header.stamp.nanosec)

    def _mtm(self, message) -> None:
        self.mtm = message

    def _run(self) -> None:
        answered = self.frame_stamp  # answer frames that arrive from now on: each within its period
        deadline = time.monotonic() + 120
        next_answer = 0.0
        while self.sent < self.count and time.monotonic() < deadline:
            stamp = self.frame_stamp
            if stamp is None or stamp == answered or self.mtm is None:
                time.sleep(0.002)
                continue
            time.sleep(max(ANSWER_AFTER_S, next_answer - time.monotonic()))
            next_answer = time.monotonic() + PERIOD_S
            goal = self.mtm
            goal.header.stamp = self.session.node.get_clock().now().to_msg()
            self.publisher.publish(goal)
            answered, self.sent = stamp, self.sent + 1

    def wait(self, timeout_s: float) -> None:
        self._thread.join(timeout_s)


def test_a_bag_recorded_from_the_sim_converts_back_to_its_trial(synthetic_dataset, tmp_path):
    from helpers.ros_recorder import TopicRecorder

    from lerobot_robot_dvrk.ros.session import RosSession

    trial_rows = _episode(synthetic_dataset, 0)
    samples = len(trial_rows)
    with running_sim(synthetic_dataset, 0, tmp_path) as sim:
        session = RosSession("bag_recorder", domain_id=sim.domain)
        try:
            recorder = TopicRecorder(session, TOPICS)
            # Every topic the sim publishes is in the bag before the first command: a topic matched but
            # not yet delivered (a camera's first frames on a loaded machine) would start the episode, which
            # holds only the frames at which every stream is recorded, at a later sample.
            _wait_for(lambda: all(recorder.count(topic) > 0 for topic in TOPICS if topic != SERVO))
            driver = Driver(session, samples)
            # The sim and the recorder subscribed to the driver's commands before it sends any.
            _wait_for(lambda: driver.publisher.get_subscription_count() >= 2)
            driver.start()
            driver.wait(120)
            assert driver.sent == samples
            # Every command in the bag, and the sim's answer to the last one (arm 2 published after it).
            _wait_for(lambda: recorder.count(SERVO) == samples)
            answered = recorder.count("/PSM2/measured_cp")
            _wait_for(lambda: recorder.count("/PSM2/measured_cp") > answered)
            recorder.write_mcap(tmp_path / "bags" / "sim-trial-1")
        finally:
            session.close()
    # A CI machine whose two cores run the sim, this process and other tests may stall a stream for more
    # than the default 0.1 s: the limit is widened, as the robot's tests widen theirs.
    settings = BagSettings(max_age_s=MAX_AGE_S)
    root = convert_bags(
        tmp_path / "bags", "local/sim", tmp_path / "dataset", settings, vcodec="h264", workers=2
    ).root

    rows = _episode(root, 0)
    ours = {
        key: np.stack(rows[key].to_numpy()).astype(np.float64)
        for key in (STATE, ACTION, ARM1_POSE, ARM1_SETPOINT, "command.arm1.pose")
    }
    theirs = {key: np.stack(trial_rows[key].to_numpy()).astype(np.float64) for key in ours}
    # Which sample each frame shows: arm 1 replays the trial exactly.
    distance = np.linalg.norm(ours[ARM1_POSE][:, None, :3] - theirs[ARM1_POSE][None, :, :3], axis=2)
    shown = distance.argmin(axis=1)
    assert distance.min(axis=1).max() < 1e-6
    # In order; the sim paces the trial by the driver's answers and its own ticks, so on a loaded machine
    # a sample may stay on screen longer than a frame period (its frame then fills two grid frames) or
    # pass within one.
    assert shown[0] == 0 and (np.diff(shown) >= 0).all() and shown[-1] >= samples - 3, shown.tolist()
    # Setpoints and commands are the trial's own values, in order, each of the row's sample or one beside
    # it: a command for t+1 read at the next frame's grid time may already be the answer to the next
    # frame (where the grid waits for late frames), and a message the recorder lost on a loaded machine
    # is held over from the sample before.
    # A command read before the sim showed the second sample is the one in force at the first: the
    # setpoint of sample 0, "the command of sample -1".
    before = {
        ARM1_SETPOINT: theirs[ARM1_SETPOINT][:0],
        "command.arm1.pose": theirs[ARM1_SETPOINT][:1],
        ACTION: np.stack(trial_rows[SETPOINT].to_numpy())[:1].astype(np.float64),
    }
    for key in (ARM1_SETPOINT, "command.arm1.pose", ACTION):
        candidates = np.concatenate([before[key], theirs[key]])
        held = _trial_sample_of(ours[key], candidates, key) - len(before[key])
        assert set((held - shown).tolist()) <= {-1, 0, 1} and (np.diff(held) >= 0).all(), key
    assert np.abs(ours[STATE][:, :3] - theirs[STATE][shown, :3]).max() < 2e-3  # the sim's model of arm 2
    for camera in RECORDED_CAMERAS:
        key = image_key(camera)
        mine = _frames(root, key)
        reference = _frames(synthetic_dataset, key)[:samples]
        assert min(psnr(a, reference[k]) for a, k in zip(mine, shown, strict=True)) > 30


def _wait_for(condition, timeout_s: float = 120.0) -> None:
    """Poll `condition` until it holds; the timeout only guards against a hang."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"not reached within {timeout_s} s"
        time.sleep(0.01)


def _trial_sample_of(mine: np.ndarray, trial: np.ndarray, key: str) -> np.ndarray:
    """For each row, the trial sample whose value of `key` it holds (exactly: position and rotation)."""
    distance = np.linalg.norm(mine[:, None, :3] - trial[None, :, :3], axis=2)
    sample = distance.argmin(axis=1)
    np.testing.assert_allclose(distance.min(axis=1), 0, atol=1e-6, err_msg=key)
    dots = np.abs(np.sum(mine[:, 3:] * trial[sample, 3:], axis=1))
    np.testing.assert_allclose(dots, 1, atol=1e-6, err_msg=key)
    return sample


def _episode(root, index: int):
    rows = frames(root)
    return rows[rows["episode_index"] == index]


def _frames(root, key: str) -> list[np.ndarray]:
    import av

    path = root / formats.VIDEO_PATH.format(video_key=key, chunk_index=0, file_index=0)
    with av.open(str(path)) as container:
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
