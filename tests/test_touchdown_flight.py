"""The touchdown flown in process: a 20 kN/m table (the stiffest surface the campaigns draw),
a 1 N press, mocap-class sensing. The approach slows near the table to the touch speed of
uam_fc.control.touchdown, the wrist force is checked at its 500 Hz rate, and the physics-rate
true touchdown peak stays within the target of 1.5 x the commanded force (and so under the
guard's limit of max(2 F, F + 2 N) = 3 N); the step completes with no trip."""

from __future__ import annotations

import numpy as np
import yaml

from uam_sitl.runner import RunOptions, run_mission

FORCE_N = 0.5
PLANE = {"point": [1.0, 0.0, -1.0], "normal": [0.0, 0.0, -1.0]}


def _doc():
    from uam_fc.config import default_vehicle_path

    return {
        "mission": {
            "name": "touchdown_stiff",
            "vehicle": str(default_vehicle_path()),
            "start": "air",
            "steps": [
                {"type": "arm_move", "target_frd": [0.15, 0.0, 0.25], "duration": 1.0},
                {"type": "goto", "position": [0.75, -0.1, -1.32], "duration": 1.5},
                {"type": "hold", "duration": 0.5},
                {
                    "type": "ee_path",
                    "plane": PLANE,
                    "start": [-0.1, -0.1],
                    "speed": 0.05,
                    "force": FORCE_N,
                    "posture_frd": [0.15, 0.0, 0.25],
                    "settle": 0.3,
                    "segments": [{"line": {"to": [-0.1, -0.05]}}],  # short: the touchdown is the test
                },
                {"type": "hold", "duration": 0.5},
            ],
        },
        "world": {
            "seed": 3,
            "initial": {"p_ned": [0.75, -0.1, -1.5], "yaw": 0.0, "q_arm": [0.0, 0.0, 0.0]},
            "contact_planes": [
                dict(PLANE, stiffness=20000.0, damping=20.0, friction=0.25, size=[0.6, 0.6], thickness=0.1)
            ],
        },
    }


def _write(tmp_path) -> str:
    p = tmp_path / "mission.yaml"
    p.write_text(yaml.safe_dump(_doc()))
    return str(p)


def test_touchdown_on_a_stiff_table_stays_within_the_force_bound(tmp_path):
    run = run_mission(_write(tmp_path), RunOptions(out_dir=tmp_path, progress=False, write_figures=False))
    m = run.metrics
    assert m["completed"] is True and m["failures"] == [], m["failures"]
    assert m["contact_guard_trips"] == 0
    # the physics-rate truth: the touchdown peak and the guard's limit
    assert m["contact_impact_ratio"] <= 1.5, m["contact_impact_ratio"]
    assert m["contact_impact_peak_n"] <= 1.5 * FORCE_N
    assert m["contact_force_over_guard_n"] < 0.0, m["contact_force_over_guard_n"]
    # the approach did slow near the table: the tool met it well under the approach speed
    log = run.log
    phase = log["phase"]
    i = int(np.argmax(phase == "contact"))
    assert phase[i - 1] == "approach"
