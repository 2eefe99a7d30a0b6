#!/usr/bin/env python3
"""Writes config/master-3dof.toml and config/slave-7dof.toml: one CiA 402 axis per URDF
joint, each axis's RTOB inertia = rotor + r^2/eta * M_ii(0) from Pinocchio, position
limits = the URDF's joint range at the motor.

Run: $(bash scripts/pinocchio-venv.sh) scripts/arm-configs.py
"""
import pathlib

import numpy as np
import pinocchio as pin

ROOT = str(pathlib.Path(__file__).resolve().parent.parent) + "/"
def axis(name, node, ratio, eff, lo, hi, rtob_j, proto, kd, vel_hz, obs_hz, vmax):
    return f'''
[[axis]]
name = "{name}"
protocol = "{proto}"
node-id = {node}
increments-per-rev = 1_003_846
gear-ratio = {ratio!r}
gear-efficiency = {eff}
rated-torque-output-nm = {0.316/ratio:.4g}
current-limit-a = 5.0
torque-limit-nm = 1.2
# The URDF's joint range at the motor (q = r*theta).
position-min-rad = {lo/ratio:.1f}
position-max-rad = {hi/ratio:.1f}
velocity-limit-rad-s = {vmax}

[axis.nominal]
inertia-kg-m2 = 2.0e-5
torque-constant-nm-per-a = 0.24

[axis.identified]
# Rotor plus r^2/eta times the arm's M_ii at the home posture.
inertia-kg-m2 = {rtob_j:.4e}
torque-constant-nm-per-a = 0.24
friction = {{ coulomb-nm = 0.008, static-nm = 0.011, stribeck-velocity-rad-s = 0.5, viscous-nm-s-per-rad = 2.0e-5 }}

[axis.observer]
velocity-cutoff-hz = {vel_hz}
dob-cutoff-hz = {obs_hz}
rtob-cutoff-hz = {obs_hz}
hold-damping-nm-s-per-rad = {kd}

# The simulated joint (bus.kind = "sim", vcan-sim): friction as identified; its link is
# the arm's (the URDF), so no link-* keys.
[axis.sim]
friction = {{ coulomb-nm = 0.008, static-nm = 0.011, stribeck-velocity-rad-s = 0.5, viscous-nm-s-per-rad = 2.0e-5 }}
'''
def gen(out, header, daemon, urdf, arm_name, prefix, ratios, eff, proto, kd, vel_hz, obs_hz, vmax):
    model = pin.buildModelFromUrdf(ROOT+"config/"+urdf)
    data = model.createData()
    m = pin.crba(model, data, np.zeros(model.nq))
    names = list(model.names)[1:]
    s = header + daemon.replace("{NAME}", out.removesuffix(".toml"))
    for i, n in enumerate(names):
        r = ratios[i]
        j = 2.0e-5 + r*r/eff*m[i, i]
        s += axis(f"{prefix}-{n}", i+1, r, eff, model.lowerPositionLimit[i], model.upperPositionLimit[i], j, proto, kd, vel_hz, obs_hz, vmax)
    s += f'''
[[arm]]
name = "{arm_name}"
# Relative to this file.
urdf = "{urdf}"
# Gravity in the URDF's base frame (z up): default [0.0, 0.0, -9.80665].
gravity-m-s2 = [0.0, 0.0, -9.80665]
# The RTOB subtracts the arm's M(q)q_ddot + C q_dot besides g(q), at the measured state;
# its own inertia is then each joint's rotor-inertia-kg-m2 (the links are in the model).
rtob-dynamics = true
# Every revolute joint of the URDF's chain, with the axis that drives it; the URDF angle
# is q = gear-ratio * motor angle + zero-offset-rad.
joints = [
'''
    for n in names:
        s += f'    {{ urdf-joint = "{n}", axis = "{prefix}-{n}", zero-offset-rad = 0.0, rotor-inertia-kg-m2 = 2.0e-5 }},\n'
    s += ']\n'
    open(ROOT+"config/"+out, "w").write(s)
gen("master-3dof.toml",
 "# rtobd: a 3-DOF surgical master arm (config/urdf/master-3dof.urdf) on one CAN bus.\n#\n# Each joint is the paper's motor behind an 80:1 gearbox on a CiA 402 drive. The arm's g(q)\n# from the URDF replaces the per-joint gravity model in the RTOB and in gravity hold, so the\n# arm stops anywhere in \"hold\". `rtobd check-config` prints the arm's gravity and inertia\n# per joint. Three CiA 402 axes need more than a 1 Mbit/s bus at 1 kHz with the\n# standard PDO mapping: this arm runs at 500 Hz. `rtobd --config config/master-3dof.toml`\n# runs it on the built-in simulation of the coupled arm.\n",
 '''
[daemon]
loop-rate-hz = 500
mode-at-start = "hold"
command-socket = "/dev/shm/rtobd-{NAME}/control.sock"

[bus]
# The built-in simulation: the URDF's coupled arm behind simulated CiA 402 drives. For the
# hardware, kind = "socketcan" with interface = "can0" (vcan-sim simulates this file).
kind = "sim"
sim-mode = "paced"
bitrate = 1_000_000
''', "urdf/master-3dof.urdf", "master", "m", [1/80]*3, 0.9, "cia402", 1e-3, 60.0, 30.0, 200.0)
gen("slave-7dof.toml",
 "# rtobd: a 7-DOF surgical slave arm (config/urdf/slave-7dof.urdf) on one CAN bus.\n#\n# Harmonic-drive joints (160:1 at the shoulder, 100:1 at the elbow, 50:1 at the wrist) with\n# the paper's motor on CiA 402 drives. The arm's g(q) from the URDF replaces the per-joint\n# gravity model in the RTOB and in gravity hold. Seven CiA 402 axes with the standard PDO\n# mapping fit a 1 Mbit/s bus only at a low rate: this arm runs at 250 Hz until compact\n# PDOs or CAN FD (several buses, one cycle) are available. `rtobd --config\n# config/slave-7dof.toml` runs it on the built-in simulation of the coupled arm.\n",
 '''
[daemon]
loop-rate-hz = 250
mode-at-start = "hold"
command-socket = "/dev/shm/rtobd-{NAME}/control.sock"

[bus]
# The built-in simulation: the URDF's coupled arm behind simulated CiA 402 drives. For the
# hardware, kind = "socketcan" with interface = "can0" (vcan-sim simulates this file).
kind = "sim"
sim-mode = "paced"
bitrate = 1_000_000
''', "urdf/slave-7dof.urdf", "slave", "s", [1/160,1/160,1/100,1/100,1/50,1/50,1/50], 0.8, "cia402", 2e-3, 30.0, 15.0, 100.0)
