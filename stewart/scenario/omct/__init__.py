"""`stewart omct`: ICAO 9625's Objective Motion Cueing Test (Attachment F) on the whole chain, the
scenario's cueing, controller, hydraulics and rigid body (docs/cueing.md, "OMCT").

    p = plan_omct(scenario, "arc")           # tests, frequencies, amplitudes, every check, estimates
    result = run_omct(p)                     # omct.json's content
    write_omct(result, "runs/omct")          # omct.json, report.md, omct_<test>.png

Modules: design (tests, frequencies, input amplitudes), execute (runs, analysis, the closed-form
prediction), report (the folder).
"""

from stewart.scenario.omct.design import FREQUENCIES_RAD_S, TESTS
from stewart.scenario.omct.execute import SCHEMA, OmctPlan, plan_omct, run_omct
from stewart.scenario.omct.report import write_omct

__all__ = ["FREQUENCIES_RAD_S", "SCHEMA", "TESTS", "OmctPlan", "plan_omct", "run_omct", "write_omct"]
