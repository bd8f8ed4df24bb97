"""MTM pose -> follower command: the absolute and the relative (clutched) mappings, in numpy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from lerobot_robot_dvrk.poses import as_pose, nearer_sign


class MtmMapping:
    """Maps MTM poses to follower poses; `engage` anchors the relative mapping."""

    def __init__(self, mode: str, scale: float, registration) -> None:
        self.mode = mode
        self.scale = float(scale)
        registration = as_pose(registration)
        self._r_reg = Rotation.from_quat(registration[3:] / np.linalg.norm(registration[3:]))
        self._t_reg = registration[:3]
        self._anchor: tuple[np.ndarray, np.ndarray] | None = None
        self._passthrough = (
            mode == "absolute"
            and self.scale == 1.0
            and np.array_equal(registration, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        )
        """The absolute mapping with the identity: the MTM pose itself, to the bit."""

    @property
    def engaged(self) -> bool:
        return self.mode == "absolute" or self._anchor is not None

    def engage(self, mtm: np.ndarray, follower: np.ndarray) -> None:
        """Anchor the relative mapping: now `mtm` commands `follower`'s pose."""
        self._anchor = (as_pose(mtm), as_pose(follower))

    def release(self) -> None:
        self._anchor = None

    def __call__(self, mtm) -> np.ndarray:
        mtm = as_pose(mtm)
        if self._passthrough:
            return mtm
        r_mtm = Rotation.from_quat(mtm[3:] / np.linalg.norm(mtm[3:]))
        if self.mode == "absolute":
            position = self._t_reg + self._r_reg.apply(self.scale * mtm[:3])
            rotation = self._r_reg * r_mtm
            reference = mtm[3:]
        else:
            if self._anchor is None:
                raise RuntimeError("the relative mapping commands only once engaged")
            mtm0, follower0 = self._anchor
            r_mtm0 = Rotation.from_quat(mtm0[3:] / np.linalg.norm(mtm0[3:]))
            position = follower0[:3] + self._r_reg.apply(self.scale * (mtm[:3] - mtm0[:3]))
            turn = self._r_reg * (r_mtm * r_mtm0.inv()) * self._r_reg.inv()
            rotation = turn * Rotation.from_quat(follower0[3:] / np.linalg.norm(follower0[3:]))
            reference = follower0[3:]
        return np.concatenate([position, nearer_sign(rotation.as_quat(), reference)])
