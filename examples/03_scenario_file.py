"""Start from a shipped scenario file, change it, validate it and run it — what the command line
does with `fleetform check FILE` and `fleetform run FILE --set KEY=VALUE`.

    python examples/03_scenario_file.py [OUTDIR]
"""

import sys
from pathlib import Path

import fleetform as ff
from fleetform.errors import ParameterError

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example-03")
out.mkdir(parents=True, exist_ok=True)

# every shipped scenario is also a file you can copy
path = ff.save(ff.load("thesis-4.3-line5-complete-consensus"), out / "line5.toml")
text = path.read_text(encoding="utf-8")
print(text[:400], "…")

# a mistake is reported with the dotted path of the field and the value, before anything runs
bad = out / "bad.toml"
bad.write_text(text.replace("mass = 1.0", "mass = -1.0", 1), encoding="utf-8")
try:
    ff.check(ff.load(str(bad)))
except ParameterError as exc:
    print("rejected:", exc)

# overrides as on the command line
sc = ff.load(str(path), ["integration.duration=10", "coupling.max_condition=1e5"])
res = ff.run(sc)
print(sc.name, "ok" if res.ok else res.fault, f"final shape error {res.shape_err[-1].max():.2e} m")
res.to_csv(out / "line5.csv")
res.to_mat(out / "line5.mat")
print("wrote", sorted(p.name for p in out.iterdir()))
