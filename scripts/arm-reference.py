#!/usr/bin/env python3
"""Reference dynamics of the shipped arm URDFs, computed by Pinocchio.

Writes tests/data/arm/<urdf stem>.json: for a few hundred random states (q within the
URDF limits, q_dot and q_ddot uniform), the inverse dynamics (RNEA), the gravity torques,
the mass matrix (CRBA), the Coriolis/centrifugal torques C(q, q_dot)q_dot, the forward
dynamics (ABA) for a random torque, and the tool frame's (the chain's last link) pose and
Jacobian (LOCAL_WORLD_ALIGNED: origin velocity and angular velocity in the base frame). tests/arm_dynamics.rs compares rtobd's arm model to
these numbers at 1e-9 relative; the file records the URDF's SHA-256 so that a changed
URDF without new reference data fails that test.

Run: $(bash scripts/pinocchio-venv.sh) scripts/arm-reference.py
"""
import hashlib
import json
import pathlib
import sys

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parent.parent
URDFS = ["config/urdf/master-3dof.urdf", "config/urdf/slave-7dof.urdf"]
TIPS = {"master-3dof": "handle", "slave-7dof": "tool_tip"}  # the chain's last link
SAMPLES = 300
GRAVITY_M_S2 = [0.0, 0.0, -9.80665]  # rtobd's default [[arm]] gravity


def reference(urdf_path: pathlib.Path, seed: int) -> dict:
    model = pin.buildModelFromUrdf(str(urdf_path))
    model.gravity.linear = np.array(GRAVITY_M_S2)
    data = model.createData()
    assert model.nq == model.nv, "continuous joints have nq != nv; not in the shipped URDFs"
    tip = model.getFrameId(TIPS[urdf_path.stem], pin.FrameType.BODY)
    rng = np.random.default_rng(seed)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    samples = []
    for _ in range(SAMPLES):
        q = rng.uniform(lower, upper)
        qd = rng.uniform(-3.0, 3.0, model.nv)
        qdd = rng.uniform(-10.0, 10.0, model.nv)
        tau_in = rng.uniform(-5.0, 5.0, model.nv)
        tau = pin.rnea(model, data, q, qd, qdd).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        c = pin.nonLinearEffects(model, data, q, qd).copy() - g
        m = pin.crba(model, data, q).copy()
        m = np.triu(m) + np.triu(m, 1).T
        aba = pin.aba(model, data, q, qd, tau_in).copy()
        pin.framesForwardKinematics(model, data, q)
        tool = data.oMf[tip]
        jac = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)
        samples.append({
            "q_rad": q.tolist(), "qd_rad_s": qd.tolist(), "qdd_rad_s2": qdd.tolist(),
            "inverse_dynamics_nm": tau.tolist(), "gravity_nm": g.tolist(),
            "coriolis_nm": c.tolist(), "mass_matrix_kg_m2": m.tolist(),
            "aba_tau_nm": tau_in.tolist(), "aba_qdd_rad_s2": aba.tolist(),
            "tool_origin_m": tool.translation.tolist(), "tool_rotation": tool.rotation.tolist(),
            "tool_jacobian": jac.tolist(),
        })
    return {
        "urdf": str(urdf_path.relative_to(ROOT)),
        "urdf_sha256": hashlib.sha256(urdf_path.read_bytes()).hexdigest(),
        "generator": f"pinocchio {pin.__version__}, scripts/arm-reference.py, seed {seed}",
        "gravity_m_s2": GRAVITY_M_S2,
        "joint_names": list(model.names)[1:],
        "moving_mass_kg": float(sum(i.mass for i in model.inertias[1:])),
        "samples": samples,
    }


def main() -> None:
    out_dir = ROOT / "tests/data/arm"
    out_dir.mkdir(parents=True, exist_ok=True)
    for seed, rel in enumerate(URDFS, start=1):
        path = ROOT / rel
        ref = reference(path, seed)
        out = out_dir / (path.stem + ".json")
        out.write_text(json.dumps(ref, indent=None, separators=(",", ":")) + "\n")
        print(f"{out.relative_to(ROOT)}: {len(ref['samples'])} samples, joints {ref['joint_names']}, "
              f"moving mass {ref['moving_mass_kg']:.3f} kg", file=sys.stderr)


if __name__ == "__main__":
    main()
