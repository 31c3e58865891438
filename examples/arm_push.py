"""A UR5 pushed along its tool axis, nominal control against IPL, with model errors.

The controller's model has +20% mass on every link and half the true viscous friction;
the tool is pushed with 5 N for 0.5 s. Run: ``python examples/arm_push.py OUT_DIR``
(writes the figure, metrics.json and the runs as .npz; default: a temporary folder).
"""

import sys
import tempfile
from pathlib import Path

from sim.studies.arms import ArmScenario, format_arm_table, run_arm

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="arm_push_"))
scenario = ArmScenario("ur5", "push", duration=2.0)  # s of simulated time
records = run_arm(scenario, ("nominal", "ipl"), out)
print(format_arm_table(records))
print(f"wrote {out}")
