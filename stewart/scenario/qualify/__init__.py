"""`stewart qualify`: the motion-base qualification battery (AGARD-AR-144's characteristics and
14 CFR Part 60's motion-system checks) per degree of freedom, on a scenario's platform, hydraulics
and controller (docs/qualification.md).

    battery = plan_battery(scenario, "cascade")          # envelope, runs, every check, estimates
    result = run_battery(battery)                          # qualify.json's content
    write_qualify(result, "runs/qualify")                  # qualify.json, report.md, figures

Modules: envelope (the limits from the stroke, valve flow, pump and supply pressure), signals (the
test signals), battery (the plan), measure (each test's figures), analysis (the signal processing,
each function checked on a known answer), execute (the runs), report (the datasheet).
"""

from stewart.scenario.qualify.battery import Battery, TestRun, plan_battery
from stewart.scenario.qualify.execute import SCHEMA, run_battery
from stewart.scenario.qualify.report import write_qualify

__all__ = ["SCHEMA", "Battery", "TestRun", "plan_battery", "run_battery", "write_qualify"]
