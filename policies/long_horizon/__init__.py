"""The long-horizon task program (issue 25): phases, their state machine and the first phase."""

from policies.long_horizon.phases import PHASE_NAMES, ProgramConfig, SwitchDetachConfig, long_horizon_phases
from policies.long_horizon.program import TASK_TEXT, Phase, PhaseContext, RunResult, run_program

__all__ = [
    "PHASE_NAMES",
    "TASK_TEXT",
    "Phase",
    "PhaseContext",
    "ProgramConfig",
    "RunResult",
    "SwitchDetachConfig",
    "long_horizon_phases",
    "run_program",
]
