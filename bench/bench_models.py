"""Per-call cost of the arm and coupled models, with Pinocchio's RNEA in the same run.

A report, not a test: prints the median and minimum over repeats (microseconds per call),
the contract's targets beside the medians with PASS/MISS, and exits 0 whatever it measures.

    .venv/bin/python bench/bench_models.py [--repeats 7] [--number 2000] [--vehicle PATH]

The calibration line (1000 float multiplications in plain Python) shows how fast the
machine runs at the moment; on a shared machine compare runs through it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

from uam_fc.config import default_vehicle_path, load_vehicle  # noqa: E402
from uam_fc.model.arm import Arm  # noqa: E402
from uam_fc.model.coupled import CoupledModel  # noqa: E402

# The targets on the 2-core reference machine, us per call (median).
TARGETS_US = {
    "Arm.inverse_dynamics": 25.0,
    "CoupledModel.derivatives": 150.0,
}


def measure(fn, repeats: int, number: int) -> tuple[float, float]:
    """(median, min) over ``repeats`` of the mean time of ``number`` calls, in us."""
    fn()  # warm up (caches, lazy imports)
    times = timeit.repeat(fn, repeat=repeats, number=number)
    per_call = [t / number * 1e6 for t in times]
    return statistics.median(per_call), min(per_call)


def calibration(repeats: int) -> tuple[float, float]:
    ns: dict = {}
    exec("def f(a, b):\n" + "    x = a * b\n" * 1000, ns)  # noqa: S102 - fixed benchmark source
    f = ns["f"]
    return measure(lambda: f(1.1, 2.2), repeats, 2000)


def pinocchio_cases(vp, q, qdot, qddot, omega, omegadot, a_lin):
    """pin.rnea on the same arm: fixed base and free-flyer base, or None without Pinocchio."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    sys.path.insert(0, str(REPO / "tests"))
    from refmodels import pinocchio_model

    fixed, _ = pinocchio_model(vp, floating=False)
    fixed_data = fixed.createData()
    floating, _ = pinocchio_model(vp, floating=True)
    floating_data = floating.createData()
    qpin = np.concatenate([np.zeros(3), [0.0, 0.0, 0.0, 1.0], q])
    v = np.concatenate([np.zeros(3), omega, qdot])
    a = np.concatenate([a_lin, omegadot, qddot])
    return {
        "pin.rnea fixed base": lambda: pin.rnea(fixed, fixed_data, q, qdot, qddot),
        "pin.rnea floating base": lambda: pin.rnea(floating, floating_data, qpin, v, a),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--vehicle", type=Path, default=default_vehicle_path())
    args = parser.parse_args(argv)

    vp = load_vehicle(args.vehicle)
    arm = Arm(vp.arm)
    cm = CoupledModel(vp)
    rng = np.random.default_rng(0)
    q = np.array([0.3, -0.7, 0.9])
    qdot, qddot = rng.normal(0.0, 1.0, 3), rng.normal(0.0, 3.0, 3)
    omega, omegadot = rng.normal(0.0, 0.5, 3), rng.normal(0.0, 2.0, 3)
    specific_force = np.array([0.3, -0.2, -9.81])
    f_tip, torque_tip = np.array([0.5, -0.3, 1.2]), np.array([0.02, 0.05, -0.01])
    p_tool = arm.forward_kinematics(q)
    x = np.zeros(19)
    x[6:10] = (0.99, 0.05, -0.08, 0.1)
    x[6:10] /= np.linalg.norm(x[6:10])
    x[3:6] = (0.4, -0.2, 0.1)
    x[10:13] = omega
    x[13:16] = q
    x[16:19] = qdot
    thrusts = np.full(4, vp.total_mass * vp.gravity / 4.0)
    joint_torques = np.array([0.0, 0.3, 0.1])
    f_tip_ned, torque_tip_ned = np.array([0.0, 0.0, -2.0]), np.array([0.0, 0.1, 0.0])

    cases = {
        "Arm.inverse_dynamics": lambda: arm.inverse_dynamics(q, qdot, qddot, omega, omegadot, specific_force),
        "Arm.inverse_dynamics (tip wrench)": lambda: arm.inverse_dynamics(
            q, qdot, qddot, omega, omegadot, specific_force, f_tip, torque_tip
        ),
        "Arm.forward_kinematics": lambda: arm.forward_kinematics(q),
        "Arm.jacobian": lambda: arm.jacobian(q),
        "Arm.inverse_kinematics": lambda: arm.inverse_kinematics(p_tool, q),
        "CoupledModel.derivatives": lambda: cm.derivatives(x, thrusts, joint_torques),
        "CoupledModel.derivatives (tip wrench)": lambda: cm.derivatives(
            x, thrusts, joint_torques, f_tip_ned, torque_tip_ned
        ),
        "CoupledModel.rk4_step (1 ms)": lambda: cm.rk4_step(x, 1e-3, thrusts, joint_torques),
    }
    # Pinocchio gets the moving-base inputs in its own terms (linear acceleration of the
    # body, gravity inside the model); only the cost matters here.
    pin_cases = pinocchio_cases(vp, q, qdot, qddot, omega, omegadot, specific_force)
    if pin_cases:
        cases.update(pin_cases)

    print(f"uam-fc model benchmark: {args.vehicle}")
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}; {args.repeats} repeats x {args.number} calls")
    cal_med, cal_min = calibration(args.repeats)
    print(f"calibration: 1000 float multiplications = {cal_med:.2f} us median ({cal_min:.2f} min)\n")
    print(f"{'call':40s} {'median us':>10s} {'min us':>9s}  target")
    results = {}
    for name, fn in cases.items():
        number = max(1, args.number // 4) if "rk4" in name else args.number
        med, lo = measure(fn, args.repeats, number)
        results[name] = med
        target = TARGETS_US.get(name)
        verdict = f"<= {target:.0f}  {'PASS' if med <= target else 'MISS'}" if target is not None else ""
        print(f"{name:40s} {med:10.2f} {lo:9.2f}  {verdict}")
    print()
    cal_med, cal_min = calibration(args.repeats)
    print(f"calibration again: {cal_med:.2f} us median ({cal_min:.2f} min)")
    if pin_cases:
        ours = results["Arm.inverse_dynamics"]
        for name in pin_cases:
            print(f"ratio Arm.inverse_dynamics / {name}: {ours / results[name]:.1f}")
    else:
        print("Pinocchio not installed: no reference timings")
    return 0


if __name__ == "__main__":
    main()
    sys.exit(0)
