"""Build your own formation in Python: four quadrotors on a square that rotates and expands,
coupled by the consensus law on a ring; one of them is hit by a gust. Write the interactive report.

    python examples/02_own_formation.py [OUTDIR]
"""

import sys
from pathlib import Path

import numpy as np

import fleetform as ff
from fleetform.coupling.graph import Coupling
from fleetform.reference import signals as sig
from fleetform.scenarios.thesis import thesis_gains
from fleetform.sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
from fleetform.vehicles.params import QuadrotorParams

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example-02")
out.mkdir(parents=True, exist_ok=True)

# the formation frame: a 6 m circle at 2 m altitude (NED: z = -2), turning with its heading
formation = Formation(rho_f=sig.circle((0.0, 0.0, -2.0), 6.0, 0.2), psi=sig.scalar_line(0.0, 0.2))
agents = []
for i in range(4):
    a = np.pi / 2 * i
    direction = np.array([np.cos(a), np.sin(a), 0.0])
    shape = sig.line(0.8 * direction, 0.02 * direction)  # the square grows by 2 cm/s
    name = f"q{i}"
    agents.append(
        Agent(
            name=name,
            params=QuadrotorParams(mass=1.2 + 0.1 * i, agent=name),  # unequal masses are fine
            gains=thesis_gains(name),
            shape=shape,
            initial=InitialState(rho=tuple(formation.rho_f(0.0) + 0.8 * direction + [0.3, -0.2, 0.1])),
            disturbance=Disturbance(force=(0.0, 1.0, 0.0), t_on=8.0, t_off=9.0) if i == 2 else None,
        )
    )
scenario = Scenario(
    agents=tuple(agents),
    formation=formation,
    integration=Integration(duration=30.0),
    coupling=Coupling.uniform([a.name for a in agents], "ring", 0.5, law="consensus"),
    name="my-square",
    description="four quadrotors on a rotating, expanding square; consensus coupling; a gust on q2",
)
analysis = ff.check(scenario)
print("thrust margins (N):", np.round(analysis["thrust_margin"], 2))
res = ff.run(scenario)
print("fault:", res.fault)
print(
    "peak shape error during the gust (m):", round(float(res.shape_err[(res.t > 8) & (res.t < 12)].max()), 3)
)
print("final ‖ρ_e‖ (m):", np.round(np.linalg.norm(res.rho_e[-1], axis=-1), 4))
ff.save(scenario, out / "my-square.toml")  # the same scenario as a file: fleetform run my-square.toml
from fleetform.viz.html import write_html_report  # noqa: E402

print("wrote", write_html_report(res, out / "report.html"))
