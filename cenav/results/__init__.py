"""Results as files: one JSON record per finished evaluation (`record`), the paper's numbers
(`paper`), the paper's three tables built from a folder of records (`tables`) and the claim
checks (`claims`). Torch-free: the CLI reads records without loading the method.
"""

from cenav.results.record import (
    FORMAT,
    FORMAT_VERSION,
    METHODS,
    CurvePoint,
    ExpertInfo,
    LevelResult,
    MachineInfo,
    ResultRecord,
    RunConfig,
    SuiteInfo,
    load_records,
    method_of,
    time_to_fraction,
)

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "METHODS",
    "CurvePoint",
    "ExpertInfo",
    "LevelResult",
    "MachineInfo",
    "ResultRecord",
    "RunConfig",
    "SuiteInfo",
    "load_records",
    "method_of",
    "time_to_fraction",
]
