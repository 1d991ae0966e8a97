"""``zpm mission``: print the Section 4 mission data and check its consistency."""

from __future__ import annotations

import argparse

import numpy as np

NAME = "mission"
HELP = "print the mission data (Section 4) and check the Table 1 states"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--file", help="mission file (.json or .toml); default: the paper's")
    p.add_argument("--write", metavar="PATH", help="write the mission to PATH (.json/.toml)")


def run(args: argparse.Namespace) -> int:
    from zpm_models.environment import EnvironmentModel
    from zpm_models.frames import omega_OI_B
    from zpm_models.mission import MissionData, paper_mission

    m = MissionData.load(args.file) if args.file else paper_mission()
    if args.write:
        m.save(args.write)
        print(f"wrote {args.write}")
    env = EnvironmentModel.from_mission(m)
    b = m.boundary
    print(f"orbit rate n = {m.orbit_rate:.6g} rad/s, radius {m.orbit_radius / 1e3:.1f} km, "
          f"t = [{m.t0:g}, {m.tf:g}] s")
    print(f"CMG limits: h_max = {m.cmg.h_max:g} Nms, hdot_max = {m.cmg.hdot_max:g} Nm")
    problems = 0
    for label, s, w, h in (("t0", b.sigma0_BO, b.omega0_BI_B, b.h0_cmg_B),
                           ("tf", b.sigmaf_BO, b.omegaf_BI_B, b.hf_cmg_B)):
        lvlh = np.linalg.norm(w - omega_OI_B(s, m.orbit_rate)) / m.orbit_rate
        t = m.t0 if label == "t0" else m.tf
        parts = env.parts_B(s, t)
        print(f"{label}: |omega - omega_o|/n = {lvlh:.2e}, |h_c| = {np.linalg.norm(h):.1f} Nms, "
              f"tau_gg = {np.round(parts['gg'], 3)} Nm, tau_aero = {np.round(parts['aero'], 3)} Nm")
        problems += int(lvlh > 1e-4)
    return problems
