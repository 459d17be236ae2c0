"""teleop-client: play one side (master or slave) of a teleop run from Python.

    import teleop_client as tc
    side = tc.join_file("runs/x/external.json")      # written by `teleop up --external master`
    report = side.run(callback)                      # def callback(tick: tc.Tick) -> tc.Sample

See README.md beside this package for the protocol it speaks and what it leaves out.
"""

from .log import fmt as format_float, two_link_columns
from .scenario import Scenario, ScenarioError, load as load_scenario
from .side import RunError, Sample, Side, TeleopError, Tick, insecure_config, join, join_file
from .wire import fingerprint

__version__ = "0.1.0"

__all__ = [
    "RunError",
    "Sample",
    "Scenario",
    "ScenarioError",
    "Side",
    "TeleopError",
    "Tick",
    "fingerprint",
    "format_float",
    "insecure_config",
    "join",
    "join_file",
    "load_scenario",
    "two_link_columns",
]
