"""``zpm nominals``: the trajectory library, the stored nominals with their missions.

Each nominal file (``zpm plan --mission M.toml -o NAME.npz``) carries its mission and its
content hash; this lists them. A file that does not load (another format version, corrupt,
not a nominal) is listed with the reason, and the exit code counts such files.
"""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "nominals"
HELP = "list stored nominal trajectories: mission, horizon, peak |h_c|, content hash"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="*", type=Path, metavar="PATH",
                   help="nominal files or folders of them (default: the shipped library, "
                        "zpm_models/data)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from zpm_models.nominal import NominalDataError, NominalTrajectory, default_nominal_path

    paths = args.paths or [default_nominal_path().parent]
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            files += sorted(p.glob("*.npz"))
        elif p.is_file():
            files.append(p)
        else:
            raise ValueError(f"paths: {p} is neither a nominal file nor a folder")
    print("| file | mission | horizon [s] | peak \\|h_c\\| [Nms] (of h_max) | content hash |")
    print("|---|---|---|---|---|")
    bad = 0
    for f in files:
        try:
            nom = NominalTrajectory.load(f)
        except (NominalDataError, OSError, ValueError, KeyError) as exc:
            print(f"| {f.name} | not loaded: {exc} | | | |")
            bad += 1
            continue
        m = nom.mission
        peak = float(np.max(np.linalg.norm(nom.grid["h_cmg_B"], axis=1)))
        print(f"| {f.name} | {m.fingerprint()[:12]} (h_max {m.cmg.h_max:g} Nms, "
              f"J_11 {m.inertia_B[0, 0]:.4g} kg m^2) | {nom.t0:g} .. {nom.tf:g} | "
              f"{peak:.1f} ({100 * peak / m.cmg.h_max:.1f} %) | "
              f"{nom.metadata['content_hash'][:12]} |")
    return bad
