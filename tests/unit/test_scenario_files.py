"""Scenario files (TOML): the shipped files against the registry's builders, lossless round trips
both ways (shipped and random scenarios), the friendly forms against the constructors they stand
for, the defaults table and graph forms, the comparison used for "equal", the command line with
files, and the reference page generated from the schema. Quadrotor files first, then unicycle
files (``vehicle = "unicycle"``)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from fleetform import cli
from fleetform.coupling.graph import Coupling, Edge
from fleetform.errors import ParameterError
from fleetform.reference import signals as sig
from fleetform.scenarios import catalog, files, registry, schema, schema_docs
from fleetform.sim.dataset import scenario_sha256
from fleetform.sim.model import Agent, Disturbance, Formation, InitialState, Integration, Scenario
from fleetform.sim.run import check
from fleetform.unicycle import model as U
from fleetform.unicycle.run import check as check_unicycle
from fleetform.vehicles.params import QuadrotorGains, QuadrotorParams

ROOT = Path(__file__).resolve().parents[2]
PAIR = ROOT / "tests" / "data" / "scenarios" / "pair.toml"
QUADROTOR = [n for n, (b, _) in registry.SCENARIOS.items() if isinstance(b(), Scenario)]
UNICYCLE = [n for n, (b, _) in registry.SCENARIOS.items() if isinstance(b(), U.UnicycleScenario)]
#: every registry scenario of a kind that has a file form
SHIPPED = QUADROTOR + UNICYCLE
UNICYCLES = ROOT / "tests" / "data" / "scenarios" / "unicycles.toml"


def _same(a, b):
    d = files.difference(a, b)
    assert d is None, d


def _round_trip(sc: Scenario) -> Scenario:
    text = files.dumps(sc)
    back = files.loads(text)
    _same(back, sc)
    assert scenario_sha256(back) == scenario_sha256(sc)  # also the types (int stays int, …)
    assert files.dumps(back) == text
    return back


# --- the comparison ------------------------------------------------------------------------------


def test_difference_sees_what_matters():
    a = registry.get("thesis-4.3-pair-k1")
    _same(a, registry.get("thesis-4.3-pair-k1"))  # separately built, equal by value
    p = np.array(a.formation.rho_f.params)
    p[1, sig.SIN_PHI] = np.nextafter(p[1, sig.SIN_PHI], 1.0)  # one ulp
    b = dataclasses.replace(
        a, formation=dataclasses.replace(a.formation, rho_f=sig.Signal(p, a.formation.rho_f.description))
    )
    assert "formation.rho_f.params[1, SIN_PHI]" in files.difference(a, b)
    c = dataclasses.replace(
        a, formation=dataclasses.replace(a.formation, rho_f=sig.Signal(a.formation.rho_f.params, "x"))
    )
    assert "formation.rho_f.description" in files.difference(a, c)
    zero = sig.constant([0.0, 0.0, 0.0])
    assert files.difference(zero, sig.constant([0.0, -0.0, 0.0])) is not None  # bit for bit
    assert files.difference(1, 1.0) is None and files.difference(0.0, -0.0) is not None
    assert files.difference((1.0, 2.0), [1.0, 2.0]) is not None
    assert files.difference(math.nan, math.nan) is None and files.difference(True, 1) is not None
    d = files.difference(a, dataclasses.replace(a, agents=(a.agents[1], a.agents[0])))
    assert d.startswith("scenario.agents[0]")


# --- shipped files --------------------------------------------------------------------------------


def test_every_scenario_has_a_shipped_file():
    assert QUADROTOR, "the registry has quadrotor scenarios"
    assert {"thesis-3.4-unicycles", "thesis-3.4-unicycles-uncoupled"} <= set(UNICYCLE)
    shipped = catalog.shipped()
    assert sorted(shipped) == sorted(SHIPPED)
    on_disk = {p.stem for p in files.SHIPPED_DIR.glob("*.toml")}
    assert on_disk == set(SHIPPED), (
        "stale or missing files: run 'fleetform scenarios --export src/fleetform/scenarios/files'"
    )


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_file_equals_the_builder(name):
    builder, _ = registry.SCENARIOS[name]
    loaded = files.load(files.SHIPPED_DIR / f"{name}.toml")
    built = builder()
    assert type(loaded) is type(built)
    d = files.difference(loaded, built)
    assert d is None, f"{d}; regenerate with 'fleetform scenarios --export src/fleetform/scenarios/files'"
    assert scenario_sha256(loaded) == scenario_sha256(built)
    _round_trip(built)
    analysis = cli.common.check_any(loaded)
    assert analysis["agents"] == built.names and analysis["law"] == built.law


def test_export_ignores_other_scenario_types(monkeypatch, tmp_path, capsys):
    class Boats:  # a scenario type that has no file form
        name = "boat-demo"

    entries = dict(registry.SCENARIOS)
    entries["boat-demo"] = (Boats, "neither a quadrotor nor a unicycle scenario")
    monkeypatch.setattr(registry, "SCENARIOS", entries)
    assert cli.main(["scenarios", "--export", str(tmp_path / "x")]) == 0
    written = sorted(p.name for p in (tmp_path / "x").iterdir())
    assert written == sorted(f"{n}.toml" for n in SHIPPED)  # no boat file, no temporary files
    assert capsys.readouterr().out.count("wrote ") == len(SHIPPED)
    for name in SHIPPED:
        assert (tmp_path / "x" / f"{name}.toml").read_text() == (
            files.SHIPPED_DIR / f"{name}.toml"
        ).read_text()


def test_package_data_includes_the_shipped_files():
    with open(ROOT / "pyproject.toml", "rb") as fh:
        data = tomllib.load(fh)["tool"]["setuptools"]["package-data"]["fleetform"]
    rel = files.SHIPPED_DIR.relative_to(ROOT / "src" / "fleetform")
    assert f"{rel.as_posix()}/*.toml" in data


# --- friendly forms mean what they say --------------------------------------------------------


def test_friendly_signals_equal_their_constructors():
    text = """
    [formation]
    rho_f = [{ kind = "circle", center = [0, 0, -1], radius = 2.0, omega = 0.5, phase = 0.25 },
             { kind = "line", p0 = [0.0, 0.0, 0.0], v = [0.0, 0.0, -0.1] }]
    psi = { kind = "segment", p0 = 0.0, p1 = 1.5, t0 = 1.0, t1 = 3.0, k = 6 }
    [[agents]]
    name = "a"
    shape = { kind = "sinusoid", amplitude = [0.1, 0.0, 0.0], omega = 2.0, phase = [0.0, 0.0, 1.0], offset = 0.3 }
    [[agents]]
    name = "b"
    shape = { kind = "helix", center = [1, 2, 3], radius = 0.5, omega = 1.0, climb = 0.1, z_amplitude = 0.2, z_phase = 0.3 }
    [[agents]]
    name = "c"
    shape = { kind = "polynomial", coeffs = [[1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.25]], description = "mine" }
    [[agents]]
    name = "d"
    shape = { kind = "terms", poly = [[1.0], [2.0, 3.0], [0.0]], sin = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, 3.0]] }
    """
    sc = files.loads(text)
    expect_rho = sig.circle((0, 0, -1), 2.0, 0.5, 0.25) + sig.line((0.0, 0.0, 0.0), (0.0, 0.0, -0.1))
    _same(sc.formation.rho_f, expect_rho)
    _same(sc.formation.psi, sig.scalar_segment(0.0, 1.5, 1.0, 3.0, 6))
    _same(sc.agents[0].shape, sig.sinusoid([0.1, 0.0, 0.0], 2.0, [0.0, 0.0, 1.0], 0.3))
    _same(sc.agents[1].shape, sig.helix((1, 2, 3), 0.5, 1.0, climb=0.1, z_amplitude=0.2, z_phase=0.3))
    poly = sig.polynomial([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.25]])
    _same(sc.agents[2].shape, sig.Signal(poly.params, "mine"))
    p = np.zeros((3, sig.NPAR))
    p[0, 0], p[1, 0], p[1, 1] = 1.0, 2.0, 3.0
    p[2, sig.SIN_A : sig.SIN_A + 3] = (1.0, 2.0, 3.0)
    np.testing.assert_array_equal(sc.agents[3].shape.params, p)
    np.testing.assert_allclose(sc.agents[0].shape(0.7), [0.3 + 0.1 * math.sin(1.4), 0.3, 0.3])
    _round_trip(sc)


def test_bare_constants_and_matrix_shorthands():
    sc = files.loads("""
    [formation]
    psi = 0.25
    [[agents]]
    name = "q"
    shape = [0, 1, 2]
    params = { inertia = [0.1, 0.2, 0.3] }
    gains = { K_nu = 0.8, K_omega = [[2.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 1.0]], k_s = [1, 2, 4] }
    """)
    a = sc.agents[0]
    _same(sc.formation.psi, sig.scalar_constant(0.25))
    _same(a.shape, sig.constant((0.0, 1.0, 2.0)))
    np.testing.assert_array_equal(a.params.inertia, np.diag([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(a.gains.K_nu, 0.8 * np.eye(3))
    assert a.gains.K_omega[0, 1] == 0.1 and a.gains.k_s == (1.0, 2.0, 4.0)
    text = files.dumps(sc)
    assert "K_nu = 0.8" in text and "inertia = [0.1, 0.2, 0.3]" in text and "shape = [0.0, 1.0, 2.0]" in text
    assert "psi = 0.25" in text
    _round_trip(sc)


def test_left_out_fields_take_the_library_defaults():
    sc = files.loads('[[agents]]\nname = "solo"\n', default_name="minimal")
    expected = Scenario(
        agents=(Agent("solo", params=QuadrotorParams(agent="solo"), gains=QuadrotorGains(agent="solo")),),
        name="minimal",
    )
    _same(sc, expected)


def test_defaults_table_and_per_agent_overrides():
    sc = files.loads("""
    [defaults.params]
    mass = 2.0
    g = 9.8
    [defaults.gains]
    k_rho = 0.5
    k_s = [0.9, 1.0, 1.1]
    [[agents]]
    name = "a"
    [[agents]]
    name = "b"
    params = { mass = 3.0 }
    gains = { k_s = [1.0, 2.0, 3.0] }
    """)
    a, b = sc.agents
    assert (a.params.mass, a.params.g, b.params.mass, b.params.g) == (2.0, 9.8, 3.0, 9.8)
    assert a.gains.k_rho == b.gains.k_rho == 0.5
    assert a.gains.k_s == (0.9, 1.0, 1.1) and b.gains.k_s == (1.0, 2.0, 3.0)
    assert a.params.inertia.tolist() == np.eye(3).tolist()  # neither: the library default
    assert a.params.agent == "a" and b.gains.agent == "b"
    text = files.dumps(sc)
    table = tomllib.loads(text)
    assert table["defaults"]["params"]["g"] == 9.8 and "mass" not in table["defaults"]["params"]
    assert [x["params"]["mass"] for x in table["agents"]] == [2.0, 3.0]
    _round_trip(sc)


@pytest.mark.parametrize("graph", ["path", "ring", "complete", "star"])
def test_graph_form_expands_like_coupling_uniform(graph):
    names = ["a", "b", "c", "d"]
    agents = "".join(f'[[agents]]\nname = "{n}"\nshape = [{i}.0, 0.0, 0.0]\n' for i, n in enumerate(names))
    sc = files.loads(f'[coupling]\nlaw = "consensus"\ngraph = "{graph}"\nk = 0.25\nk_nu = 0.5\n{agents}')
    _same(sc.coupling, Coupling.uniform(names, graph, 0.25, law="consensus", k_nu=0.5))
    pairs = {"path": 3, "ring": 4, "complete": 6, "star": 3}[graph]
    assert len(sc.coupling.edges) == pairs
    assert f'graph = "{graph}"' in files.dumps(sc)
    _round_trip(sc)


def test_edges_form_and_k_nu_default():
    sc = files.loads("""
    [coupling]
    law = "thesis"
    max_condition = 100.0
    [[coupling.edges]]
    a = "x"
    b = "y"
    k_rho = 2
    [[coupling.edges]]
    a = "z"
    b = "x"
    k_rho = 0.5
    k_nu = 0.25
    [[agents]]
    name = "x"
    [[agents]]
    name = "y"
    shape = [1.0, 0.0, 0.0]
    [[agents]]
    name = "z"
    shape = [0.0, 1.0, 0.0]
    """)
    assert sc.coupling == Coupling(law="thesis", edges=(Edge("x", "y", 2, None), Edge("z", "x", 0.5, 0.25)),
                                   max_condition=100.0)  # fmt: skip
    assert isinstance(sc.coupling.edges[0].k_rho, int)  # integers stay integers
    assert "edges = [" in files.dumps(sc) and "graph" not in files.dumps(sc)
    _round_trip(sc)


def test_disturbance_t_off_forms():
    base = '[[agents]]\nname = "a"\n[agents.disturbance]\nforce = [0.0, 0.1, 0.0]\nt_on = 1.0\n'
    for extra in ("", 't_off = "inf"\n', "t_off = inf\n"):
        d = files.loads(base + extra).agents[0].disturbance
        assert d == Disturbance(force=(0.0, 0.1, 0.0), t_on=1.0, t_off=math.inf)
    d = files.loads(base + "t_off = 2.5\n").agents[0].disturbance
    assert d.t_off == 2.5
    with pytest.raises(
        ParameterError, match=r"agents\[a\]\.disturbance\.t_off: must be a finite number or \"inf\", got nan"
    ):
        files.loads(base + "t_off = nan\n")


def test_initial_attitude_forms():
    R = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix()
    rows = tomli_w.dumps({"R": R.tolist()})
    sc = files.loads(f'[[agents]]\nname = "a"\n[agents.initial]\n{rows}')
    np.testing.assert_array_equal(sc.agents[0].initial.R, R)
    assert sc.agents[0].initial.rpy == (0.0, 0.0, 0.0)
    _round_trip(sc)
    sc = files.loads('[[agents]]\nname = "a"\ninitial = { rpy = [0.1, 0.0, 0.2] }\n')
    assert sc.agents[0].initial.rpy == (0.1, 0.0, 0.2) and sc.agents[0].initial.R is None


# --- errors: one line, the path, the value ------------------------------------------------------


@pytest.mark.parametrize(
    "text, match",
    [
        ('[[agents]]\nname = "a"\nshape = { kind = "line", p0 = [0.0, 0, 0], vv = [1, 0, 0] }\n',
         r"^<string>: agents\[a\]\.shape\.vv: unknown key; did you mean 'v'\? .*, got \[1, 0, 0\]$"),
        ('[[agents]]\nname = "a"\nshape = { kind = "circel", center = [0, 0, 0], radius = 1, omega = 1 }\n',
         r"^<string>: agents\[a\]\.shape\.kind: unknown signal kind; did you mean 'circle'\? .*, got \"circel\"$"),
        ('[[agents]]\nname = "a"\nshape = { kind = "line", p0 = [0.0, 0, 0], v = [1, 0] }\n',
         r"agents\[a\]\.shape\.v: must have as many values as p0 \(3\), got \[1, 0\]"),
        ('[[agents]]\nname = "a"\nshape = { value = [0, 0, 0] }\n', r"agents\[a\]\.shape\.kind: required key is missing"),
        ('[formation]\nrho_f = [{ kind = "circle", center = [0, 0, 0], radius = 1, omega = 1 }, '
         '{ kind = "sinusoid", amplitude = [1, 0, 0], omega = 2 }]\n[[agents]]\nname = "a"\n',
         r"formation\.rho_f: cannot add .* component 0 has a sinusoid term in both"),
        ('[formation]\nrho_f = [{ kind = "line", p0 = [0, 0, 0], v = [1, 0, 0] }, { kind = "line", p0 = 1 }]\n'
         '[[agents]]\nname = "a"\n', r"formation\.rho_f\[1\]\.v: required key is missing"),
        ('[formation]\npsi = { kind = "segment", p0 = 0, p1 = 1, t0 = 2, t1 = 1 }\n[[agents]]\nname = "a"\n',
         r"formation\.psi\.t1: must be > t0 = 2, got 1$"),
        ('[formation]\naxis = [0, 0, 0]\n[[agents]]\nname = "a"\n', r"formation\.axis: must be a non-zero vector, got \[0, 0, 0\]"),
        ('[[agents]]\nname = "a"\n[[agents]]\nname = "a"\nparams = { mass = "x" }\n',
         r"agents\[1\]\.params\.mass: must be a number, got \"x\""),  # duplicate names: by index
        ('[coupling]\ngraph = "ring"\nk = 1\n[[agents]]\nname = "a"\n', r"coupling\.law: required with edges or graph"),
        ('[coupling]\nlaw = "thesis"\nk = 1\n[[agents]]\nname = "a"\n', r"coupling\.k: only with coupling\.graph.*, got 1$"),
        ('[coupling]\nlaw = "thesis"\ngraph = "tree"\nk = 1\n[[agents]]\nname = "a"\n',
         r"coupling\.graph: must be one of 'path', 'ring', 'complete' or 'star', got \"tree\""),
        ('seed = -1\n[[agents]]\nname = "a"\n', r"^<string>: seed: must be ≥ 0, got -1$"),
        ('[[agents]]\nname = "a"\ngains = { p = 0.5 }\n', r"agents\[a\]\.gains\.p: must be ≥ 1, got 0\.5"),
        ('[[agents]]\nname = "a"\ngains = { K_nu = [[1, 0], [0, 1]] }\n', r"agents\[a\]\.gains\.K_nu: must be a number \(×I\)"),
    ],
)  # fmt: skip
def test_errors_name_path_and_value(text, match):
    with pytest.raises(ParameterError, match=match) as info:
        files.loads(text)
    assert "\n" not in str(info.value)


def test_toml_syntax_error_has_line_and_column():
    with pytest.raises(ParameterError, match=r"^f\.toml: line 2, column 8: invalid TOML: ") as info:
        files.loads('name = "x"\nseed = \n', "f.toml")
    assert "\n" not in str(info.value)


def test_dumps_refuses_what_a_file_cannot_hold(tmp_path):
    sc = files.loads('[[agents]]\nname = "a"\n')
    flagged = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], printed_forms=4),))
    target = tmp_path / "s.toml"
    target.write_text("old")
    with pytest.raises(ParameterError, match=r"agents\[a\]\.printed_forms: .*, got 4"):
        files.save(flagged, target)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["s.toml"]
    both = InitialState(rpy=(0.1, 0.0, 0.0), R=np.eye(3))
    odd = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], initial=both),))
    with pytest.raises(ParameterError, match=r"agents\[a\]\.initial\.rpy: unused when R is given"):
        files.dumps(odd)


def test_save_is_atomic_and_overwrites(tmp_path):
    sc = registry.get("thesis-4.3-single")
    path = files.save(sc, tmp_path / "sub" / "single.toml")
    assert [p.name for p in path.parent.iterdir()] == ["single.toml"]
    files.save(dataclasses.replace(sc, seed=7), path)
    assert [p.name for p in path.parent.iterdir()] == ["single.toml"]
    back = files.load(path)
    assert back.seed == 7 and back.name == "thesis-4.3-single"
    assert files.load(PAIR).name == "pair"
    (tmp_path / "unnamed.toml").write_text('[[agents]]\nname = "a"\n')
    assert files.load(tmp_path / "unnamed.toml").name == "unnamed"  # name defaults to the stem


# --- random scenarios: objects -> file -> objects ----------------------------------------------

FINITE = st.floats(allow_nan=False, allow_infinity=False)
SMALL = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
POS = st.floats(min_value=1e-3, max_value=1e3)
SLOT = st.one_of(st.just(0.0), st.just(-0.0), FINITE)
NAMES = st.lists(
    st.from_regex(r"[A-Za-z][A-Za-z0-9_\-]{0,5}", fullmatch=True), min_size=1, max_size=4, unique=True
)
TEXT = st.text(max_size=24)
NUMBER = st.one_of(POS, st.integers(min_value=1, max_value=10**6))


@st.composite
def signals(draw, m: int):
    kind = draw(
        st.sampled_from(["terms", "terms", "constant", "line", "sinusoid", "segment", "helix", "sum"])
    )
    vec = st.lists(SMALL, min_size=m, max_size=m)
    if kind == "constant":
        return sig.constant(draw(vec))
    if kind == "line":
        return sig.line(draw(vec), draw(vec))
    if kind == "sinusoid":
        return sig.sinusoid(draw(vec), draw(vec), draw(vec), draw(vec))
    if kind == "segment" or kind == "sum":
        t0 = draw(SMALL)
        s = sig.segment(draw(vec), draw(vec), t0, t0 + draw(POS), draw(st.integers(1, sig.MAX_SEG_K)))
        return s + sig.sinusoid(draw(vec), draw(vec), draw(vec)) if kind == "sum" else s
    if kind == "helix" and m == 3:
        return sig.helix(
            draw(vec), draw(SMALL), draw(SMALL), draw(SMALL), draw(SMALL), draw(SMALL), draw(SMALL)
        )
    p = np.array([[draw(SLOT) for _ in range(sig.NPAR)] for _ in range(m)])
    for c in range(m):
        if draw(st.booleans()):
            p[c, sig.SEG_DELTA] = draw(st.sampled_from([0.0, -0.0]))  # absent: t0, t1, k are free
        else:
            t0 = draw(SMALL)
            p[c, sig.SEG_T0 : sig.SEG_K + 1] = (
                t0,
                t0 + draw(POS),
                draw(FINITE.filter(bool)),
                draw(st.integers(1, 6)),
            )
    return sig.Signal(p, draw(TEXT))


def _spd(draw):
    kind = draw(st.sampled_from(["scalar", "diag", "full"]))
    if kind == "scalar":
        return draw(POS) * np.eye(3)
    if kind == "diag":
        return np.diag([draw(POS) for _ in range(3)])
    Q = Rotation.from_quat([draw(st.floats(-1, 1)) for _ in range(3)] + [1.0]).as_matrix()
    M = Q @ np.diag([draw(st.floats(0.1, 10)) for _ in range(3)]) @ Q.T
    return 0.5 * (M + M.T)


@st.composite
def scenarios(draw):
    names = draw(NAMES)
    agents = []
    for nm in names:
        R = None
        if draw(st.booleans()):
            R = Rotation.from_quat([draw(st.floats(-1, 1)) for _ in range(3)] + [0.5]).as_matrix()
        vec3 = st.tuples(FINITE, FINITE, FINITE)
        initial = InitialState(
            rho=draw(vec3),
            nu=draw(vec3),
            rpy=(0.0, 0.0, 0.0) if R is not None else draw(vec3),
            R=R,
            omega=draw(vec3),
        )
        dist = None
        if draw(st.booleans()):
            t_on = draw(SMALL)
            t_off = draw(st.one_of(st.just(math.inf), POS))
            dist = Disturbance(draw(vec3), draw(vec3), t_on, t_off if t_off == math.inf else t_on + t_off)
        agents.append(Agent(
            name=nm,
            params=QuadrotorParams(mass=draw(POS), inertia=_spd(draw), g=draw(POS), f_min=draw(POS), agent=nm),
            gains=QuadrotorGains(
                k_rho=draw(POS), K_nu=_spd(draw), kappa=draw(POS),
                k_s=tuple(draw(st.lists(POS, min_size=3, max_size=3, unique=True))), K_omega=_spd(draw),
                p=draw(st.floats(1.0, 4.0)), agent=nm,
            ),
            shape=draw(signals(3)), initial=initial, disturbance=dist,
        ))  # fmt: skip
    law = draw(st.sampled_from(["none", "thesis", "consensus"]))
    max_condition = draw(st.floats(1.5, 1e12))
    if len(names) > 1 and draw(st.booleans()):
        coupling = Coupling.uniform(names, draw(st.sampled_from(schema.GRAPHS)), draw(NUMBER), law=law,
                                    k_nu=draw(st.one_of(st.none(), NUMBER)), max_condition=max_condition)  # fmt: skip
    else:
        pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]
        chosen = draw(st.lists(st.sampled_from(pairs), unique=True)) if pairs else []
        edges = tuple(
            Edge(
                *((b, a) if draw(st.booleans()) else (a, b)), draw(NUMBER), draw(st.one_of(st.none(), NUMBER))
            )
            for a, b in chosen
        )
        coupling = Coupling(law=law, edges=edges, max_condition=max_condition)
    dt = draw(NUMBER)
    integration = Integration(
        dt=dt, duration=dt * draw(st.integers(1, 1000)), control=draw(st.sampled_from(["zoh", "continuous"])),
        hold=draw(st.integers(1, 50)), record_every=draw(st.integers(1, 50)), e_max=draw(NUMBER),
        check_samples=draw(st.integers(1, 5000)), allow_thrust_margin=draw(st.booleans()),
    )  # fmt: skip
    axis = draw(st.tuples(SMALL, SMALL, SMALL).filter(any))
    formation = Formation(
        rho_f=draw(signals(3)), psi=draw(signals(1)), axis=axis, min_separation=draw(st.floats(0, 10))
    )
    return Scenario(
        agents=tuple(agents), formation=formation, integration=integration, coupling=coupling,
        name=draw(TEXT), description=draw(TEXT), seed=draw(st.integers(0, 2**63 - 1)),
    )  # fmt: skip


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_random_scenarios_round_trip(sc):
    _round_trip(sc)


# --- random files: file -> objects -> file ---------------------------------------------------------


@st.composite
def friendly(draw, m: int):
    """A friendly signal table (as a user writes it) and the Signal it stands for."""
    vals = st.lists(st.one_of(SMALL, st.integers(-100, 100)), min_size=m, max_size=m)
    kind = draw(
        st.sampled_from(["bare", "constant", "line", "polynomial", "sinusoid", "segment", "circle", "thesis"])
    )
    if kind == "bare":
        v = draw(vals)
        return v, sig.constant(v)
    if kind == "constant":
        v = draw(vals)
        return {"kind": "constant", "value": v}, sig.constant(v)
    if kind == "line":
        p0, v = draw(vals), draw(vals)
        return {"kind": "line", "p0": p0, "v": v}, sig.line(p0, v)
    if kind == "polynomial":
        rows = draw(st.lists(vals, min_size=1, max_size=sig.NPOLY))
        return {"kind": "polynomial", "coeffs": rows}, sig.polynomial(rows)
    if kind == "sinusoid":
        a, w, ph = draw(vals), draw(vals), draw(vals)
        return {"kind": "sinusoid", "amplitude": a, "omega": w, "phase": ph}, sig.sinusoid(a, w, ph)
    if kind == "segment":
        p0, p1, t0, k = draw(vals), draw(vals), draw(SMALL), draw(st.integers(4, 6))
        t1 = t0 + draw(POS)
        return {"kind": "segment", "p0": p0, "p1": p1, "t0": t0, "t1": t1, "k": k}, sig.segment(
            p0, p1, t0, t1, k
        )
    if kind == "circle" and m == 3:
        c, r, w = draw(vals), draw(SMALL), draw(SMALL)
        return {"kind": "circle", "center": c, "radius": r, "omega": w}, sig.circle(c, r, w)
    if kind == "thesis" and m == 3:
        return {"kind": "thesis_487a"}, sig.thesis_487a()
    v = draw(vals)
    return {"kind": "line", "p0": v, "v": v}, sig.line(v, v)


@st.composite
def friendly_sums(draw, m: int):
    spec, s = draw(friendly(m))
    if isinstance(spec, dict) and draw(st.booleans()):  # plus a polynomial term: always addable
        rows = draw(st.lists(st.lists(SMALL, min_size=m, max_size=m), min_size=1, max_size=3))
        return [spec, {"kind": "polynomial", "coeffs": rows}], s + sig.polynomial(rows)
    return spec, s


@settings(max_examples=60, deadline=None)
@given(friendly_sums(3), friendly_sums(1), st.lists(friendly_sums(3), min_size=1, max_size=3))
def test_random_files_round_trip(rho_f, psi, shapes):
    doc = {
        "formation": {"rho_f": rho_f[0], "psi": psi[0]},
        "agents": [{"name": f"q{i}", "shape": spec} for i, (spec, _) in enumerate(shapes)],
    }
    text = tomli_w.dumps(doc)  # written by another TOML writer: also arrays of tables for sums
    sc = files.loads(text)
    _same(sc.formation.rho_f, rho_f[1])
    _same(sc.formation.psi, psi[1])
    for a, (_, s) in zip(sc.agents, shapes, strict=True):
        _same(a.shape, s)
    again = files.dumps(sc)
    back = files.loads(again)
    _same(back, sc)
    assert files.dumps(back) == again


# --- the command line with files ----------------------------------------------------------------


def test_check_file_prints_the_analysis(tmp_path, capsys):
    path = tmp_path / "ring.toml"
    path.write_text(schema.EXAMPLE)
    assert cli.main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("triangle-climb: valid; 3 agents, law thesis")
    assert (
        "3 edges: uav1-uav2 (k_rho 1, k_nu 1), uav2-uav3 (k_rho 1, k_nu 1), uav3-uav1 (k_rho 1, k_nu 1)"
        in out
    )
    assert "1 component: {uav1, uav2, uav3}" in out
    # K̃ = I − L of the 3-ring with k̃ = 1: eigenvalues 1 − {0, 3, 3}; |−2| / |1| = 2
    assert "K_tilde_nu = I - L_nu: eigenvalues [-2, -2, 1], condition number 2" in out
    # thesis bound m Σ_j |[K̃⁻¹]_ij| (k_rho + ‖K_nu‖₂): K̃⁻¹ has rows (0, ½, ½): 2 m
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("  uav")}
    assert float(lines["uav1"][2]) == pytest.approx(2.0) and float(lines["uav3"][2]) == pytest.approx(2.4)
    assert float(lines["uav3"][3]) == pytest.approx(float(lines["uav3"][1]) - 2.4, abs=1e-4)
    assert cli.main(["check", str(path), "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["K_tilde_rho_condition"] == pytest.approx(2.0) and doc["components"] == [
        ["uav1", "uav2", "uav3"]
    ]


def test_check_shipped_file_and_set(capsys):
    path = files.SHIPPED_DIR / "thesis-4.3-pair-k1.toml"
    assert cli.main(["check", str(path), "--set", "integration.duration=2.0"]) == 0
    out = capsys.readouterr().out
    assert "thesis-4.3-pair-k1: valid; 2 agents, law thesis, 2 s" in out and "eigenvalues [-1, 1]" in out
    assert cli.main(["check", str(path), "--set", "agents.uav1.gains.k_rho=9"]) == 2
    line = capsys.readouterr().err.strip()
    # K̃⁻¹ of the pair swaps the agents: uav1's larger gain raises uav2's bound (thesis law)
    assert line.startswith(f"error: {path}: agent 'uav2': gains:") and "\n" not in line


def test_name_resolution(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert catalog.scenario_path("thesis-4.3-single") is None  # a registry name wins
    assert catalog.scenario_path("x.toml") == Path("x.toml")  # missing, but a file by its suffix
    assert catalog.scenario_path("not-a-name") is None
    Path("plain").write_text(PAIR.read_text())
    assert catalog.scenario_path("plain") == Path("plain")  # an existing file without suffix
    assert catalog.resolve("plain").name == "pair"
    with pytest.raises(ParameterError, match=r"x\.toml: no such scenario file"):
        catalog.resolve("x.toml")


def test_run_file_writes_results(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "short.toml").write_text(PAIR.read_text())
    assert cli.main(["run", "short.toml", "--quiet"]) == 0
    assert {p.name for p in (tmp_path / "out" / "short").iterdir()} >= {
        "result.nc", "errors.png", "paths.png", "report.html"
    }  # fmt: skip
    assert capsys.readouterr().err == ""


# --- the reference page --------------------------------------------------------------------------


def test_docs_page_is_generated_from_the_schema():
    page = (ROOT / "docs" / "scenario-files.md").read_text(encoding="utf-8")
    assert page == schema_docs.render_docs(), (
        "regenerate: python -m fleetform.scenarios.schema_docs > docs/scenario-files.md"
    )


def test_docs_list_every_field_with_unit_and_default():
    page = schema_docs.render_docs()
    for model, fields in schema.all_fields().items():
        for f in fields:
            if f == "kind":
                continue
            assert f"| `{f}` |" in page, f"{model}.{f} is not documented"
    for kind in schema.SIGNAL_KINDS:
        assert f'### kind = "{kind}"' in page
    assert "| `mass` | number | > 0, finite | kg | 1.0 |" in page
    assert "| `dt` | number | > 0, finite | s | 0.001 |" in page


def test_documented_defaults_are_the_library_defaults():
    """The page's defaults are read from the dataclasses; a file that leaves a field out gets
    exactly that default (so the page, the loader and the library agree)."""
    sc = files.loads('[[agents]]\nname = "a"\n')
    for _, model in schema.TABLES:
        for info in model.model_fields.values():
            lib = (info.json_schema_extra or {}).get("lib")
            if lib is None:
                continue
            cls, field = lib
            obj = {
                Integration: sc.integration, Formation: sc.formation, Coupling: sc.coupling,
                QuadrotorParams: sc.agents[0].params, QuadrotorGains: sc.agents[0].gains,
                InitialState: sc.agents[0].initial, Scenario: sc, Disturbance: Disturbance(),
            }.get(cls)  # fmt: skip
            want = schema._doc_default(cls, field)
            if obj is None:  # the defaults of a table's own dataclass, as its validation normalizes them
                obj, want = cls(), getattr(cls(**{field: want}), field)
            assert files.value_text(getattr(obj, field)) == files.value_text(want)


def test_schema_covers_the_dataclasses():
    """Every field of the objects has a key in the file (a new field needs a schema entry)."""
    covered = {
        Integration: schema.IntegrationModel, Formation: schema.FormationModel, InitialState: schema.InitialModel,
        Disturbance: schema.DisturbanceModel, QuadrotorParams: schema.ParamsModel, QuadrotorGains: schema.GainsModel,
        Edge: schema.EdgeModel, Coupling: schema.CouplingModel, Agent: schema.AgentModel, Scenario: schema.ScenarioModel,
    }  # fmt: skip
    not_in_files = {"agent", "printed_forms"}  # the name label (set on loading); negative-control flags
    for cls, model in covered.items():
        missing = {f.name for f in dataclasses.fields(cls) if f.init} - set(model.model_fields) - not_in_files
        assert not missing, f"{cls.__name__}: {missing}"


def test_the_documented_example_is_valid():
    sc = files.loads(schema.EXAMPLE, "example")
    analysis = check(sc)
    assert analysis["agents"] == ["uav1", "uav2", "uav3"] and analysis["law"] == "thesis"
    assert sc.agents[2].params.mass == 1.2 and sc.agents[0].params.mass == 1.0
    np.testing.assert_array_equal(sc.agents[0].params.inertia, np.diag([0.02, 0.02, 0.04]))
    np.testing.assert_allclose(sc.formation.rho_f(10.0), [5.0, 0.0, -2.0])  # line + finished climb
    _round_trip(sc)


# === unicycle files (vehicle = "unicycle") =========================================================


def _unicycle(**kw) -> U.UnicycleScenario:
    return U.UnicycleScenario(**kw)


def test_vehicle_key_selects_the_schema():
    quad = files.loads('[[agents]]\nname = "a"\n')
    _same(files.loads('vehicle = "quadrotor"\n[[agents]]\nname = "a"\n'), quad)  # the default, explicit
    uni = files.loads('vehicle = "unicycle"\n[[agents]]\nname = "a"\n', default_name="minimal")
    expected = _unicycle(
        agents=(U.UnicycleAgent("a", params=U.UnicycleParams(agent="a"), gains=U.UnicycleGains(agent="a")),),
        name="minimal",
    )
    _same(uni, expected)  # every left-out field takes the library default
    assert "vehicle" not in files.dumps(quad)  # quadrotor files leave it to its default
    assert files.dumps(uni).splitlines()[1] == 'vehicle = "unicycle"'
    for value, match in (
        ('"unicycel"', r"^<string>: vehicle: must be one of 'quadrotor' or 'unicycle'; did you mean 'unicycle'\?, got \"unicycel\"$"),
        ("1", r"^<string>: vehicle: must be one of 'quadrotor' or 'unicycle', got 1$"),
        ('"boat"', r"^<string>: vehicle: must be one of 'quadrotor' or 'unicycle', got \"boat\"$"),
    ):  # fmt: skip
        with pytest.raises(ParameterError, match=match):
            files.loads(f'vehicle = {value}\n[[agents]]\nname = "a"\n')
    # the schemas differ: a quadrotor key in a unicycle file is unknown, and the other way round
    with pytest.raises(ParameterError, match=r"agents\[a\]\.params\.g: unknown key"):
        files.loads('vehicle = "unicycle"\n[[agents]]\nname = "a"\nparams = { g = 9.81 }\n')
    with pytest.raises(ParameterError, match=r"^<string>: controller: unknown key"):
        files.loads('controller = { realisation = "offaxle" }\n[[agents]]\nname = "a"\n')


def test_unicycle_forms_equal_their_constructors():
    sc = files.loads("""
    vehicle = "unicycle"
    name = "forms"
    seed = 3
    [integration]
    dt = 0.004
    duration = 2
    on_wheel_saturation = "stop"
    [formation]
    rho_f = { kind = "line", p0 = [1.0, 2.0], v = [0.5, 0.0] }
    psi = 0.25
    v_min = 0.01
    [controller]
    realisation = "offaxle"
    offaxle_distance = 0.3
    [defaults.params]
    mass = 2.0
    wheel_base = 0.25
    [defaults.gains]
    k_rho = 3.0
    K_nu = [1.0, 2.0]
    [[agents]]
    name = "a"
    shape = [0.0, 1.0]
    initial = { rho_e = [0.5, -0.5], nu_e = [0.1, 0.0], phi_e = 0.2 }
    [[agents]]
    name = "b"
    shape = { kind = "sinusoid", amplitude = [0.1, 0.0], omega = 2.0 }
    params = { mass = 3.0, wheel_force_max = 50 }
    gains = { K_nu = [[2.0, 0.5], [0.5, 2.0]], p = "linear" }
    initial = { rho = [1, 2], phi = 0.5, v = 0.75 }
    [[agents]]
    name = "c"
    initial = { phi_e = 0.1 }
    """)
    assert isinstance(sc, U.UnicycleScenario)
    params = dict(mass=2.0, wheel_base=0.25)
    expected = _unicycle(
        agents=(
            U.UnicycleAgent(
                "a", params=U.UnicycleParams(**params, agent="a"),
                gains=U.UnicycleGains(k_rho=3.0, K_nu=np.diag([1.0, 2.0]), agent="a"),
                shape=sig.constant((0.0, 1.0)), initial=U.InitialErrors(rho_e=(0.5, -0.5), nu_e=(0.1, 0.0), phi_e=0.2),
            ),
            U.UnicycleAgent(
                "b", params=U.UnicycleParams(mass=3.0, wheel_base=0.25, wheel_force_max=50.0, agent="b"),
                gains=U.UnicycleGains(k_rho=3.0, K_nu=np.array([[2.0, 0.5], [0.5, 2.0]]), p=None, agent="b"),
                shape=sig.sinusoid([0.1, 0.0], 2.0, 0.0), initial=U.InitialState(rho=(1, 2), phi=0.5, v=0.75),
            ),
            U.UnicycleAgent(
                "c", params=U.UnicycleParams(**params, agent="c"),
                gains=U.UnicycleGains(k_rho=3.0, K_nu=np.diag([1.0, 2.0]), agent="c"),
                initial=U.InitialState(phi_e=0.1),  # neither form's own keys: the state form
            ),
        ),
        formation=U.PlanarFormation(rho_f=sig.line((1.0, 2.0), (0.5, 0.0)), psi=sig.scalar_constant(0.25), v_min=0.01),
        controller=U.UnicycleController("offaxle", 0.3),
        integration=U.UnicycleIntegration(dt=0.004, duration=2, on_wheel_saturation="stop"),
        name="forms", seed=3,
    )  # fmt: skip
    _same(sc, expected)
    assert isinstance(sc.integration.duration, int) and isinstance(sc.agents[1].initial.rho[0], int)
    assert sc.agents[1].gains.p is None and sc.agents[1].gains.input_bound() == math.inf
    text = files.dumps(sc)
    table = tomllib.loads(text)
    assert table["agents"][1]["gains"]["p"] == "linear" and table["agents"][0]["gains"]["K_nu"] == [1.0, 2.0]
    assert table["agents"][0]["initial"] == {
        "rho_e": [0.5, -0.5],
        "nu_e": [0.1, 0.0],
        "omega_e": 0.0,
        "phi_e": 0.2,
    }
    assert set(table["agents"][1]["initial"]) == {"rho", "phi", "v", "omega", "phi_e"}
    _round_trip(sc)


@pytest.mark.parametrize(
    "text, match",
    [
        ('[[agents]]\nname = "a"\ngains = { p = 0.5 }\n', r"agents\[a\]\.gains\.p: must be ≥ 1, got 0\.5$"),
        ('[[agents]]\nname = "a"\ngains = { p = "lin" }\n', r'agents\[a\]\.gains\.p: must be a number ≥ 1 or "linear", got "lin"$'),
        ('[[agents]]\nname = "a"\ngains = { K_nu = [1, 2, 3] }\n',
         r"agents\[a\]\.gains\.K_nu: must be a number \(×I\), 2 numbers \(diagonal\) or 2 rows of 2 numbers, got \[1, 2, 3\]$"),
        ('[[agents]]\nname = "a"\ngains = { K_nu = [[1, 0.5], [0, 1]] }\n',
         r"^<string>: agents\[a\]\.gains\.K_nu: must be symmetric, got \[\[1\.0, 0\.5\], \[0\.0, 1\.0\]\]$"),
        ('[defaults.gains]\nK_nu = [1.0, -2.0]\n[[agents]]\nname = "a"\n',
         r"^<string>: defaults\.gains\.K_nu: must be positive definite, got eigenvalues \[-2\.0, 1\.0\]$"),
        ('[[agents]]\nname = "a"\nparams = { wheel_radius = -0.1 }\n', r"agents\[a\]\.params\.wheel_radius: must be > 0, got -0\.1$"),
        ('[[agents]]\nname = "a"\ninitial = { phi = "0" }\n', r'agents\[a\]\.initial\.phi: must be a number, got "0"$'),
        ('[[agents]]\nname = "a"\ninitial = { v = 1.0, nu_e = [0.0, 0.0] }\n',
         r"agents\[a\]\.initial: give the state \(rho, phi, v, omega\) or the errors .* not both, got \{ v = 1\.0, nu_e = \[0\.0, 0\.0\] \}$"),
        ('[[agents]]\nname = "a"\ninitial = { rho_err = [0.0, 0.0] }\n', r"agents\[a\]\.initial\.rho_err: unknown key; did you mean 'rho_e'\?"),
        ('[[agents]]\nname = "a"\n[agents.disturbance]\nforce = [0.0, 0.1, 0.0]\n', r"agents\[a\]\.disturbance: unknown key"),
        ('[[agents]]\nname = "a"\nshape = { kind = "circle", center = [0, 0, 0], radius = 1, omega = 1 }\n',
         r"agents\[a\]\.shape: must have 2 components, got 3"),
        ('[formation]\npsi = [0.0, 1.0]\n[[agents]]\nname = "a"\n', r"formation\.psi: must have 1 component, got 2"),
        ('[formation]\nv_min = 0\n[[agents]]\nname = "a"\n', r"formation\.v_min: must be > 0, got 0$"),
        ('[integration]\ncheck_samples = 1\n[[agents]]\nname = "a"\n', r"integration\.check_samples: must be ≥ 2, got 1$"),
        ('[integration]\non_wheel_saturation = "warn"\n[[agents]]\nname = "a"\n',
         r"integration\.on_wheel_saturation: must be one of 'clip' or 'stop', got \"warn\"$"),
        ('[integration]\ndt = 0.01\nduration = 0.001\n[[agents]]\nname = "a"\n', r"integration\.duration: must be ≥ dt = 0\.01, got 0\.001$"),
        ('[integration]\nhold = 2\n[[agents]]\nname = "a"\n', r"integration\.hold: unknown key"),  # quadrotor-only
        ('[controller]\noffaxle_distance = 0\n[[agents]]\nname = "a"\n', r"controller\.offaxle_distance: must be > 0, got 0$"),
        ('[coupling]\nlaw = "thesis"\nedges = [{ a = "a", b = "z", k_rho = 1.0 }]\n[[agents]]\nname = "a"\n',
         r"coupling\.edges\[0\].*unknown agent 'z'"),
        ('[[agents]]\nname = "a"\n[[agents]]\nname = "a"\n', r'agents\[1\]\.name: duplicate agent name .*, got "a"$'),
        ('name = "x"\n', r"^<string>: agents: required key is missing$"),
    ],
)  # fmt: skip
def test_unicycle_errors_name_path_and_value(text, match):
    with pytest.raises(ParameterError, match=match) as info:
        files.loads('vehicle = "unicycle"\n' + text)
    assert "\n" not in str(info.value)


def test_dumps_refuses_an_initial_of_another_type():
    sc = files.loads('vehicle = "unicycle"\n[[agents]]\nname = "a"\n')
    odd = dataclasses.replace(sc, agents=(dataclasses.replace(sc.agents[0], initial=InitialState()),))
    with pytest.raises(
        ParameterError, match=r"agents\[a\]\.initial: must be an InitialState or InitialErrors"
    ):
        files.dumps(odd)
    with pytest.raises(TypeError, match="UnicycleScenario"):
        files.dumps(object())


@pytest.mark.parametrize("name", UNICYCLE)
def test_shipped_unicycle_files_round_trip_both_ways(name):
    """file -> objects -> file gives the shipped text itself, objects -> file -> objects the
    builder's scenario; the check's analysis of the loaded one is the builder's."""
    path = files.SHIPPED_DIR / f"{name}.toml"
    text = path.read_text(encoding="utf-8")
    loaded = files.load(path)
    assert isinstance(loaded, U.UnicycleScenario) and text.splitlines()[1] == 'vehicle = "unicycle"'
    assert files.dumps(loaded) == text
    built = registry.get(name)
    _same(_round_trip(built), built)
    assert check_unicycle(loaded) == check_unicycle(built)


def test_unicycle_save_and_load(tmp_path):
    sc = registry.get("thesis-3.4-unicycles")
    path = files.save(dataclasses.replace(sc, seed=11), tmp_path / "u.toml")
    back = files.load(path)
    assert isinstance(back, U.UnicycleScenario) and back.seed == 11 and back.name == sc.name
    _same(dataclasses.replace(back, seed=0), sc)


def test_unicycle_documented_defaults_are_the_library_defaults():
    sc = files.loads('vehicle = "unicycle"\n[[agents]]\nname = "a"\n')
    objects = {
        U.UnicycleIntegration: sc.integration, U.PlanarFormation: sc.formation, U.UnicycleController: sc.controller,
        U.UnicycleParams: sc.agents[0].params, U.UnicycleGains: sc.agents[0].gains,
        U.InitialState: sc.agents[0].initial, U.InitialErrors: U.InitialErrors(), U.UnicycleScenario: sc,
    }  # fmt: skip
    seen = set()
    for _, model in schema.UNICYCLE_TABLES:
        for info in model.model_fields.values():
            lib = (info.json_schema_extra or {}).get("lib")
            if lib is None:
                continue
            cls, field = lib
            seen.add(cls)
            got = files.value_text(getattr(objects[cls], field))
            assert got == files.value_text(schema._doc_default(cls, field)), (cls.__name__, field)
    assert seen == set(objects)
    page = schema_docs.render_docs()
    assert "| `wheel_base` | number | > 0, finite | m | 0.5 |" in page
    assert "| `dt` | number | > 0, finite | s | 0.002 |" in page  # the unicycle default, not 0.001
    assert '| `p` | number or "linear" | ≥ 1, finite |  | 1.0 |' in page
    assert "## Unicycle files" in page and "### [controller] (unicycle)" in page


def test_unicycle_schema_covers_the_dataclasses():
    covered = {
        U.UnicycleIntegration: schema.UnicycleIntegrationModel, U.PlanarFormation: schema.UnicycleFormationModel,
        U.UnicycleController: schema.UnicycleControllerModel, U.UnicycleParams: schema.UnicycleParamsModel,
        U.UnicycleGains: schema.UnicycleGainsModel, U.InitialState: schema.UnicycleInitialModel,
        U.InitialErrors: schema.UnicycleInitialModel, U.UnicycleAgent: schema.UnicycleAgentModel,
        U.UnicycleScenario: schema.UnicycleScenarioModel, Coupling: schema.CouplingModel,
    }  # fmt: skip
    for cls, model in covered.items():
        missing = {f.name for f in dataclasses.fields(cls) if f.init} - set(model.model_fields) - {"agent"}
        assert not missing, f"{cls.__name__}: {missing}"


def test_the_documented_unicycle_example_is_valid():
    sc = files.loads(schema.UNICYCLE_EXAMPLE, "example")
    analysis = check_unicycle(sc)
    assert analysis["agents"] == ["r1", "r2", "r3"] and analysis["law"] == "consensus"
    assert isinstance(sc.agents[1].initial, U.InitialErrors) and isinstance(
        sc.agents[0].initial, U.InitialState
    )
    np.testing.assert_array_equal(sc.agents[2].gains.K_nu, np.diag([2.0, 3.0]))
    np.testing.assert_array_equal(sc.agents[0].gains.K_nu, 2.0 * np.eye(2))
    np.testing.assert_allclose(sc.formation.rho_f(math.pi), [0.0, 3.0], atol=1e-12)  # 3 (cos t/2, sin t/2)
    assert min(analysis["v_r_min"]) > sc.formation.v_min
    _round_trip(sc)


# --- random unicycle scenarios: objects -> file -> objects ---------------------------------------

SCALAR = st.one_of(FINITE, st.integers(-(10**6), 10**6))


def _spd2(draw):
    kind = draw(st.sampled_from(["scalar", "diag", "full"]))
    if kind == "scalar":
        return draw(POS) * np.eye(2)
    if kind == "diag":
        return np.diag([draw(POS) for _ in range(2)])
    a = draw(st.floats(-math.pi, math.pi))
    Q = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    M = Q @ np.diag([draw(st.floats(0.1, 10)) for _ in range(2)]) @ Q.T
    return 0.5 * (M + M.T)


def _couplings(draw, names):
    law = draw(st.sampled_from(["none", "thesis", "consensus"]))
    max_condition = draw(st.floats(1.5, 1e12))
    if len(names) > 1 and draw(st.booleans()):
        return Coupling.uniform(names, draw(st.sampled_from(schema.GRAPHS)), draw(NUMBER), law=law,
                                k_nu=draw(st.one_of(st.none(), NUMBER)), max_condition=max_condition)  # fmt: skip
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]
    chosen = draw(st.lists(st.sampled_from(pairs), unique=True)) if pairs else []
    edges = tuple(
        Edge(*((b, a) if draw(st.booleans()) else (a, b)), draw(NUMBER), draw(st.one_of(st.none(), NUMBER)))
        for a, b in chosen
    )
    return Coupling(law=law, edges=edges, max_condition=max_condition)


@st.composite
def unicycle_scenarios(draw):
    names = draw(NAMES)
    agents = []
    for nm in names:
        vec2 = st.tuples(SCALAR, SCALAR)
        if draw(st.booleans()):
            initial = U.InitialState(rho=draw(vec2), phi=draw(SCALAR), v=draw(SCALAR), omega=draw(SCALAR),
                                     phi_e=draw(SCALAR))  # fmt: skip
        else:
            initial = U.InitialErrors(
                rho_e=draw(vec2), nu_e=draw(vec2), phi_e=draw(SCALAR), omega_e=draw(SCALAR)
            )
        agents.append(U.UnicycleAgent(
            name=nm,
            params=U.UnicycleParams(mass=draw(POS), inertia=draw(POS), wheel_base=draw(POS),
                                    wheel_radius=draw(POS), wheel_force_max=draw(POS), agent=nm),
            gains=U.UnicycleGains(k_rho=draw(POS), K_nu=_spd2(draw), c_R=draw(POS), c_omega=draw(POS),
                                  p=draw(st.one_of(st.none(), st.floats(1.0, 4.0))), agent=nm),
            shape=draw(signals(2)), initial=initial,
        ))  # fmt: skip
    dt = draw(NUMBER)
    integration = U.UnicycleIntegration(
        dt=dt, duration=dt * draw(st.integers(1, 1000)), record_every=draw(st.integers(1, 50)), e_max=draw(NUMBER),
        check_samples=draw(st.integers(2, 5000)), v_eps=draw(NUMBER),
        on_wheel_saturation=draw(st.sampled_from(["clip", "stop"])),
    )  # fmt: skip
    formation = U.PlanarFormation(
        rho_f=draw(signals(2)),
        psi=draw(signals(1)),
        v_min=draw(NUMBER),
        min_separation=draw(st.floats(0, 10)),
    )
    controller = U.UnicycleController(draw(st.sampled_from(U.REALISATIONS)), draw(NUMBER))
    return U.UnicycleScenario(
        agents=tuple(agents), formation=formation, coupling=_couplings(draw, names), controller=controller,
        integration=integration, name=draw(TEXT), description=draw(TEXT), seed=draw(st.integers(0, 2**63 - 1)),
    )  # fmt: skip


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(unicycle_scenarios())
def test_random_unicycle_scenarios_round_trip(sc):
    back = _round_trip(sc)
    assert isinstance(back, U.UnicycleScenario)
    assert [type(a.initial) for a in back.agents] == [type(a.initial) for a in sc.agents]


# --- random unicycle files: file -> objects -> file ------------------------------------------------


@st.composite
def unicycle_agent_tables(draw, name: str):
    """An agent table as a user writes it (some keys left out, any K_nu form) and the agent it
    stands for (given no [defaults])."""
    shape, s = draw(friendly_sums(2))
    table: dict = {"name": name, "shape": shape}
    gains, gkw = {}, {}
    form = draw(st.sampled_from(["none", "scalar", "diag", "rows"]))
    if form != "none":
        K = _spd2(draw)
        gkw["K_nu"] = (
            K if form == "rows" else (np.diag(np.diag(K)) if form == "diag" else K[0, 0] * np.eye(2))
        )
        gains["K_nu"] = K.tolist() if form == "rows" else (np.diag(K).tolist() if form == "diag" else K[0, 0])
    p = draw(st.one_of(st.none(), st.just("linear"), st.floats(1.0, 4.0)))
    if p is not None:
        gains["p"], gkw["p"] = p, (None if p == "linear" else p)
    if gains:
        table["gains"] = gains
    num = st.one_of(SMALL, st.integers(-100, 100))
    vec = st.lists(num, min_size=2, max_size=2)
    if draw(st.booleans()):
        keys = draw(st.lists(st.sampled_from(["rho", "phi", "v", "omega", "phi_e"]), unique=True))
        cls = U.InitialState
    else:
        keys = draw(st.lists(st.sampled_from(["rho_e", "nu_e", "omega_e", "phi_e"]), unique=True, min_size=1))
        keys = keys if set(keys) - {"phi_e"} else [*keys, "rho_e"]
        cls = U.InitialErrors
    initial = {k: draw(vec if k in ("rho", "rho_e", "nu_e") else num) for k in keys}
    table["initial"] = initial
    agent = U.UnicycleAgent(
        name, params=U.UnicycleParams(agent=name), gains=U.UnicycleGains(**gkw, agent=name), shape=s,
        initial=cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in initial.items()}),
    )  # fmt: skip
    return table, agent


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(friendly_sums(2), friendly_sums(1), st.integers(1, 3), st.data())
def test_random_unicycle_files_round_trip(rho_f, psi, n, data):
    tables = [data.draw(unicycle_agent_tables(f"r{i}")) for i in range(n)]
    doc = {
        "vehicle": "unicycle",
        "formation": {"rho_f": rho_f[0], "psi": psi[0]},
        "agents": [t for t, _ in tables],
    }
    text = tomli_w.dumps(doc)  # written by another TOML writer
    sc = files.loads(text, default_name="random")
    expected = _unicycle(
        agents=tuple(a for _, a in tables),
        formation=U.PlanarFormation(rho_f=rho_f[1], psi=psi[1]),
        name="random",
    )
    _same(sc, expected)
    again = files.dumps(sc)
    back = files.loads(again)
    _same(back, sc)
    assert files.dumps(back) == again


# --- the command line with unicycle files -----------------------------------------------------------


def test_check_and_run_a_unicycle_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "u.toml").write_text(UNICYCLES.read_text())
    assert cli.main(["check", "u.toml"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("unicycles: valid; 2 unicycles, law thesis, realisation backstepping, 0.01 s")
    assert "1 edge: r1-r2 (k_rho 1, k_nu 1)" in out
    rows = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("  r")}
    assert float(rows["r1"][1]) == pytest.approx(0.8)  # v_r = |1 − 0.2| m/s on the unit circle
    assert float(rows["r2"][1]) == pytest.approx(1.2)
    assert cli.main(["check", "u.toml", "--set", "controller.realisation=offaxle"]) == 0
    out = capsys.readouterr().out
    rows = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.startswith("  r")}
    assert "realisation offaxle" in out and rows["r1"][3] == "-"  # offaxle: no a-priori force bound
    assert cli.main(["run", "u.toml", "--quiet"]) == 0
    written = {p.name for p in (tmp_path / "out" / "u").iterdir()}
    assert written >= {"result.nc", "errors.png", "paths.png", "wheels.png"}
    assert capsys.readouterr().err == ""
    from fleetform.sim.dataset import load_netcdf

    ds = load_netcdf(tmp_path / "out" / "u" / "result.nc")
    assert ds.attrs["scenario"] == "unicycles" and ds.sizes["agent"] == 2


def test_check_shipped_unicycle_file_with_set(capsys):
    path = files.SHIPPED_DIR / "thesis-3.4-unicycles.toml"
    assert cli.main(["check", str(path), "--set", "integration.duration=2.0"]) == 0
    assert "thesis-3.4-unicycles: valid; 2 unicycles, law consensus, realisation backstepping, 2 s" in (
        capsys.readouterr().out
    )
    assert cli.main(["check", str(path), "--set", "formation.v_min=1.0"]) == 2  # r1's reference: 0.8 m/s
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"error: {path}: agent 'r1': reference: speed v_r = 0.8 m/s ≤ formation.v_min = 1")
    assert "\n" not in line
