"""The four plugin kinds, each an abstract base class, and the optional capabilities they may declare."""

from exoframe.kinds.base import Plugin, PluginConfig
from exoframe.kinds.capabilities import (
                                         ArmLengthSensing,
                                         HardwareEstop,
                                         ReportsClearance,
                                         ReportsContactNormal,
                                         ReportsWrench,
                                         TorqueSensing,
                                         has_capability,
                                         normal_direction_into,
)
from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy
from exoframe.kinds.mapping import Mapping, MappingContext, MappingResult
from exoframe.kinds.master import MasterContext, MasterDevice, MasterState
from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState

#: entry-point group per kind
GROUPS = {
    "masters": "exoframe.masters",
    "slaves": "exoframe.slaves",
    "mappings": "exoframe.mappings",
    "feedback": "exoframe.feedback",
}

#: base class per kind, for checking that a loaded plugin is what its group says
BASES = {
    "masters": MasterDevice,
    "slaves": SlaveRobot,
    "mappings": Mapping,
    "feedback": FeedbackStrategy,
}

__all__ = [
    "GROUPS", "BASES", "Plugin", "PluginConfig",
    "MasterDevice", "MasterState", "MasterContext",
    "SlaveRobot", "SlaveState", "SlaveContext",
    "Mapping", "MappingContext", "MappingResult",
    "FeedbackStrategy", "FeedbackInput", "FeedbackOutput", "FeedbackContext",
    "ArmLengthSensing", "HardwareEstop", "ReportsClearance", "ReportsContactNormal", "ReportsWrench",
    "TorqueSensing", "has_capability", "normal_direction_into",
]
