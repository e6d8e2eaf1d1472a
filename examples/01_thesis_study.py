"""Run one of the thesis's Section 4.3 studies, print its final errors and write its figures.

python examples/01_thesis_study.py [OUTDIR]
"""

import sys

import numpy as np

import fleetform as ff

out = sys.argv[1] if len(sys.argv) > 1 else "out/example-01"

for name, text in ff.scenarios().items():
    print(f"{name:40s} {text[:70]}")

# two quadrotors, thesis coupling k̃ = 5 (4.86a): the detour of Figures 4.3-4.5
res = ff.run("thesis-4.3-pair-k5")
assert res.ok, res.fault
e = res.error_norms()
print("peak ‖ρ_e‖ per agent (m):", np.round(e["rho_e"].max(axis=0), 3))
print("final errors:", {k: f"{v[-1].max():.1e}" for k, v in e.items()})
print(
    "peak ‖ρ̃‖ (generalized coordinates, 4.62):",
    np.round(np.linalg.norm(res.rho_tilde, axis=-1).max(axis=0), 3),
)
files = res.plot(out)
res.to_netcdf(f"{out}/result.nc")
print(f"wrote {len(files)} figures and result.nc to {out}/")
