"""LeRobot policy plugin: the paper's baselines dvrk_cnn, dvrk_rnn, dvrk_gru, dvrk_lstm.

Importing the package registers the four config types with LeRobot (LeRobot imports every installed
`lerobot_policy_*` distribution at start-up) and the package's processor step (a saved preprocessor
names it, and LeRobot rebuilds saved pipelines from its step registry); the models load only when
LeRobot asks for them, from `modeling_dvrk`. It also registers the steps any LeRobot policy can be
trained with (ACT, Diffusion: docs/policies.md): relative pose actions and the extra state vector.
"""

from .configuration_dvrk import (
    DvrkCnnConfig,
    DvrkGruConfig,
    DvrkLstmConfig,
    DvrkRnnConfig,
)
from .processor_dvrk import UnpackEnvironmentStateStep
from .processor_extra_state import ExtraStateStep
from .processor_relative_actions import (
    AbsolutePoseActionsStep,
    RelativePoseActionsStep,
    bind_chunk_anchor,
    pair_relative_steps,
)

__all__ = [
    "AbsolutePoseActionsStep",
    "DvrkCnnConfig",
    "DvrkGruConfig",
    "DvrkLstmConfig",
    "DvrkRnnConfig",
    "ExtraStateStep",
    "RelativePoseActionsStep",
    "UnpackEnvironmentStateStep",
    "bind_chunk_anchor",
    "pair_relative_steps",
]
