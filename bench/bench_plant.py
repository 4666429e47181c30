#!/usr/bin/env python3
"""Cost of one 1 kHz plant step (motors, servos, contact plane, disturbances, sensors) on
both engines; target <= 150 us on MuJoCo. Prints medians; always exits 0."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "sitl"))

from uam_fc.config import load_vehicle  # noqa: E402
from uam_fc.messages import ActuatorCommand, ArmCommand  # noqa: E402
from uam_sitl.plant import Plant  # noqa: E402
from uam_sitl.world import ContactPlane, World  # noqa: E402


def step_cost_us(engine: str, steps: int) -> tuple[float, float]:
    vp = load_vehicle(ROOT / "config" / "vehicle.yaml")
    plane = ContactPlane(point_ned=(0.0, 0.0, -1.0 + 0.25), normal_ned=(0.0, 0.0, -1.0))
    world = World(contact_planes=(plane,), ground=None, initial_p_ned=np.array((0.0, 0.0, -1.0)))
    plant = Plant(vp, world, engine=engine)
    cmd = ActuatorCommand(0.0, np.full(4, 0.6), True)
    arm_cmd = ArmCommand(0.0, np.array((0.1, -0.3, 0.4)))
    times = []
    for k in range(steps):
        t0 = time.perf_counter_ns()
        plant.step(cmd if k % 2 == 0 else None, arm_cmd if k % 10 == 0 else None)
        times.append(time.perf_counter_ns() - t0)
    t = np.array(times[steps // 10 :]) * 1e-3
    return float(np.median(t)), float(np.percentile(t, 99))


def main() -> int:
    for engine, steps, target in (("mujoco", 5000, 150.0), ("rk4", 1000, None)):
        med, p99 = step_cost_us(engine, steps)
        verdict = "" if target is None else f"  target <= {target:.0f} us  {'PASS' if med <= target else 'MISS'}"
        print(f"Plant.step ({engine:6s}): median {med:7.1f} us  p99 {p99:7.1f} us{verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
