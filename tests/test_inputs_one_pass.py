"""Inputs are validated one way: the scenario first, into a validated object, then the campaign against it.

The scenario module imports nothing from the campaign module (nor does any other input module), the
campaign module imports the scenario module at its top only, and the validated scenario answers
every question the campaign's validation asks about a parameter: which paths exist for the truth
and for the guidance's knowledge, their nominal values, domains, units and columns, why a path
cannot be dispersed, and the rules between parameters.  The messages are pinned word for word.
"""
import ast
import tomllib
import math
import pickle
import warnings
from pathlib import Path

import pytest

from mc.errors import InputError
from mc.inputs import campaign as C
from mc.inputs import scenario as S

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ROOT / "mc" / "inputs"
NOMINAL = ROOT / "campaigns" / "thesis-mc-nominal.toml"
INS = {"navigation.model": "ins", "navigation.alignment_tilt_mrad": 0.3}

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


def _imports(path):
    """``[(module imported, inside a function or class)]`` of every import statement of a module of mc/inputs."""
    tree = ast.parse(path.read_text())
    local = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
             for n in ast.walk(f) if n is not f}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = ["mc", "inputs"][: 3 - node.level] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out += [(mod, id(node) in local)] + [(f"{mod}.{a.name}", id(node) in local) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, id(node) in local) for a in node.names]
    return out


def test_no_input_module_imports_the_campaign_module():
    for path in INPUTS.glob("*.py"):
        if path.name in ("campaign.py", "__init__.py"):
            continue
        bad = [m for m, _ in _imports(path) if m == "mc.inputs.campaign" or m.startswith("mc.inputs.campaign.")]
        assert not bad, f"{path.name} imports the campaign module: {bad}"


def test_the_campaign_module_imports_the_other_input_modules_at_its_top_only():
    imports = _imports(INPUTS / "campaign.py")
    assert ("mc.inputs.scenario", False) in imports
    local = [m for m, inside in imports if inside and m.startswith("mc.")]
    assert not local, f"function-local imports in mc/inputs/campaign.py: {local}"


def test_the_validated_scenario_answers_every_question_about_its_parameters():
    sc = S.load_scenario(NOMINAL)
    P, K = sc.parameters(), sc.knowledge()
    assert sc.paths("truth") == list(P) and sc.paths("guidance") == list(K)
    assert "vehicle.stage[1].propellant_kg" in P and "vehicle.stage[1].propellant_kg" not in K
    for target, table in (("truth", P), ("guidance", K)):
        for path, nominal in table.items():
            prm = sc.parameter(path, target)
            assert (prm.path, prm.target, prm.unit) == (path, target, S.unit_of(path))
            assert prm.nominal == nominal or (math.isnan(prm.nominal) and math.isnan(nominal))
            assert prm.domain is S.parameter_domain(path, target)  # the loader's own object (SECTIONS)
            assert prm.column == (path if target == "truth" else "knowledge." + path)
    assert sc.parameter("vehicle.stage[2].mass_flow_kg_s").domain is S.SECTIONS["stage"]["mass_flow_kg_s"][3]
    assert sc.parameter("vehicle.liftoff_mass_kg", "guidance").domain is S.SECTIONS["knowledge"]["liftoff_mass_kg"][3]
    assert sc.parameter("release.velocity_m_s.x").unit == "m/s"
    for path, target in (("vehicle.nope", "truth"), ("vehicle.stage[1].propellant_kg", "guidance"),
                         ("navigation.gyro_bias_deg_h", "truth"), ("vehicle.cd_scale", "both")):
        with pytest.raises(KeyError):
            sc.parameter(path, target)
    assert sc.law == "igm-thesis" and sc.navigation_model == "perfect" and sc.ins_groups() == {}
    # the rules between parameters, and the bound each sets on one dispersed value (the others nominal)
    assert [r.key for r in sc.rules()] == [r.key for r in S.cross_rules(2)]
    assert sc.rule_bounds([]) == [] and sc.rule_bounds(["vehicle.cd_scale"]) == []
    [(rule, dom)] = sc.rule_bounds(["vehicle.stage[2].propellant_kg"])
    assert rule.key == "vehicle.liftoff_mass_kg" and dom.bounds_rule() == "must be < 1700"
    [(rule, dom)] = sc.rule_bounds(["release.altitude_m"])
    assert rule.key == "target.altitude_m" and dom.bounds_rule() == "must be < 220000"


def test_why_a_path_cannot_be_dispersed_in_the_campaigns_words():
    sc = S.load_scenario(NOMINAL)
    ins = S.load_scenario(NOMINAL, INS)
    assert sc.parameter_problem("vehicle.stage[1].isp_s", "both") is None
    assert ins.parameter_problem("navigation.gyro_bias_deg_h", "truth") is None
    assert sc.parameter_problem("navigation.gyro_bias_deg_h", "truth") == (
        "'navigation.gyro_bias_deg_h' is a parameter of the INS, and this scenario's navigation is 'perfect' "
        "(set navigation.model = \"ins\")")
    assert ins.parameter_problem("sensor.bias_m_s2.x", "truth") == (
        "'sensor.bias_m_s2.x': with navigation.model = \"ins\" the accelerometer is the INS's; disperse its "
        "navigation.* parameters instead")
    assert ins.parameter_problem("navigation.fixed.accel_bias_micro_g.x", "both") == (
        "'navigation.fixed.accel_bias_micro_g.x' is an error of the INS (truth): applies_to must be \"truth\"")
    assert sc.parameter_problem("vehicle.nope", "truth") == (
        f"unknown parameter path 'vehicle.nope' for this scenario (known: {', '.join(sc.parameters())})")
    assert sc.parameter_problem("vehicle.stage[1].propellant_kg", "guidance") == (
        f"the guidance has no knowledge of 'vehicle.stage[1].propellant_kg' (it knows: {', '.join(sc.knowledge())})")


def test_the_campaign_words_only_where_the_scenarios_answer_goes(tmp_path, monkeypatch):
    f = tmp_path / "c.toml"
    f.write_text(f'schema_version = 1\nscenario = "{NOMINAL}"\nruns = 4\nseed = 1\nsampling = "random"\n\n'
                 '[[dispersion]]\npath = "vehicle.cd_scale"\ndistribution = { dist = "normal", sigma = 0.1 }\n')
    monkeypatch.setattr(S.Scenario, "parameter_problem", lambda self, path, applies_to: f"no: {path} {applies_to}")
    with pytest.raises(InputError) as e:
        C.load_campaign(f)
    assert str(e.value) == f"{f}: dispersion[1].path: no: vehicle.cd_scale truth"


def test_campaign_scenario_names_the_file_to_blame(tmp_path):
    raw = tomllib.loads(NOMINAL.read_text())
    sc = S.campaign_scenario(raw, "s.toml", "text", {"guidance.law": "igm-flight"}, "c.toml")
    assert sc.law == "igm-flight" and (sc.file, sc.text) == ("s.toml", "text")
    assert sc.data == S.load_scenario(NOMINAL, {"guidance.law": "igm-flight"}).data
    cases = [  # (raw changed, overrides, the error)
        ({"vehicle.liftoff_mass_kg": -1.0}, {"guidance.law": "pid"},
         "s.toml: vehicle.liftoff_mass_kg: must be > 0 (got -1.0)"),  # the scenario's own error first
        ({}, {"guidance.law": "pid"},
         "c.toml: overrides.\"guidance.law\": must be one of ['e-guidance', 'igm-flight', 'igm-thesis', 'peg'] "
         "(got 'pid')"),
        ({}, {"vehicle.stage[2].propellant_kg": 6000.0},
         "c.toml: overrides: vehicle.liftoff_mass_kg: must exceed the loaded propellant plus jettisoned masses "
         "(10800 kg)"),
        ({}, {"vehicle.stage[3].isp_s": 1.0}, "c.toml: overrides.\"vehicle.stage[3].isp_s\": index 3 is not in 1 .. 2 "
                                               "(counted from 1)"),
    ]
    for change, ov, want in cases:
        r = S.apply_overrides(raw, change)
        with pytest.raises(InputError) as e:
            S.campaign_scenario(r, "s.toml", "", ov, "c.toml")
        assert str(e.value) == want
    with pytest.raises(InputError) as e:
        S.check_overrides("c.toml", {"guidance": {"law": "igm-flight"}})
    assert str(e.value) == ("c.toml: overrides.guidance: must be a quoted dotted scenario key such as \"guidance.law\" "
                            "or \"vehicle.stage[2].propellant_kg\" (write the dotted key in quotes: \"guidance.KEY\" "
                            "= ...)")


def test_for_flight_carries_e_guidance_s_target_and_no_text():
    sc = S.load_scenario(NOMINAL)
    fl = sc.for_flight()
    assert fl.text == "" and fl.data is sc.data and fl.file == sc.file
    eg = S.load_scenario(NOMINAL, {"guidance.law": "e-guidance", "guidance.e_guidance.time_of_flight_s": 200.0,
                                   "guidance.e_guidance.insertion_range_angle_deg": 10.0})
    fl = pickle.loads(pickle.dumps(eg.for_flight()))
    assert fl.e_guidance_target() == eg.e_guidance_target() == (200.0, math.radians(10.0))
    assert fl._e_guidance_target == (200.0, math.radians(10.0))


def _campaign(tmp_path, disp, overrides="", head='sampling = "random"'):
    f = tmp_path / "c.toml"
    f.write_text(f'schema_version = 1\nscenario = "{NOMINAL}"\nruns = 40\nseed = 1\n{head}\n'
                 f'{overrides}\n[[dispersion]]\n{disp}\n')
    return f


INS_OVR = '[overrides]\n"navigation.model" = "ins"\n'
#: (dispersion, overrides, sampling line, key, message): the campaign's errors about a parameter, word for word
ERRORS = [
    ('path = "navigation.gyro_bias_deg_h"\ndistribution = { dist = "normal", mean = 1.0, sigma = 1.0 }', "", "",
     "dispersion[1].path", "'navigation.gyro_bias_deg_h' is a parameter of the INS, and this scenario's navigation "
                           "is 'perfect' (set navigation.model = \"ins\")"),
    ('path = "sensor.bias_m_s2.x"\ndistribution = { dist = "normal", sigma = 0.01 }', INS_OVR, "",
     "dispersion[1].path", "'sensor.bias_m_s2.x': with navigation.model = \"ins\" the accelerometer is the INS's; "
                           "disperse its navigation.* parameters instead"),
    ('path = "navigation.fixed.accel_bias_micro_g.x"\napplies_to = "both"\n'
     'distribution = { dist = "normal", sigma = 100.0 }', INS_OVR, "",
     "dispersion[1].path", "'navigation.fixed.accel_bias_micro_g.x' is an error of the INS (truth): applies_to must "
                           "be \"truth\""),
    ('path = "vehicle.stage[1].mass_flow_kg_s"\ndistribution = { dist = "uniform", low = -5.0, high = -1.0 }', "", "",
     "dispersion[1].distribution", "puts all of its probability outside the domain of vehicle.stage[1].mass_flow_kg_s "
                                   "(must be > 0): no run could be flown"),
    ('path = "vehicle.liftoff_mass_kg"\ndistribution = { dist = "uniform", low = 10.0, high = 20.0 }', "", "",
     "dispersion[1].distribution", "puts all of its probability outside the domain of vehicle.liftoff_mass_kg with the "
                                   "other parameters nominal (must be > 6350): no run could be flown"),
    ('path = "vehicle.stage[1].mass_flow_kg_s"\napplies_to = "guidance"\nlevels = [-1.0, 30.0]', "",
     'sampling = "grid"', "dispersion[1].levels",
     "level -1.0 is outside the domain of 'vehicle.stage[1].mass_flow_kg_s' (must be > 0)"),
    ('path = "vehicle.stage[1].mass_flow_kg_s"\nstart = -1.0\nstop = 30.0\nnum = 3', "", 'sampling = "grid"',
     "dispersion[1].start", "level -1.0 is outside the domain of 'vehicle.stage[1].mass_flow_kg_s' (must be > 0)"),
    ('path = "vehicle.cd_scale"\ndistribution = { dist = "normal", sigma = 0.1 }',
     '[overrides]\n"target.altitude_m" = 5000.0\n', "", 'overrides."target.altitude_m"',
     "target altitude 5000 m must be above the release altitude 10000 m"),
]


@pytest.mark.parametrize("disp, overrides, head, key, message", ERRORS,
                         ids=["ins-path-perfect", "sensor-path-ins", "ins-path-guidance", "all-outside",
                              "all-outside-rule", "grid-level-knowledge", "grid-linspace", "override-rule"])
def test_the_campaigns_errors_about_parameters_word_for_word(tmp_path, disp, overrides, head, key, message):
    f = _campaign(tmp_path, disp, overrides, head or 'sampling = "random"')
    with pytest.raises(InputError) as e:
        C.load_campaign(f)
    assert (e.value.file, e.value.key, e.value.message) == (str(f), key, message)


#: (dispersion, the warning after "FILE: dispersion[1].distribution: ")
WARNINGS = [
    ('path = "vehicle.stage[2].propellant_kg"\ndistribution = { dist = "normal", sigma = 300.0 }',
     "puts probability outside the parameter's domain: vehicle.stage[2].propellant_kg (must be > 0): 1.19e-07 "
     "(1.19e-05 %); vehicle.stage[2].propellant_kg with the other parameters nominal (rule of vehicle.liftoff_mass_kg) "
     "(must be < 1700): 0.309 (30.9 %); those runs (about 12 of 40) become invalid_input rows, not flown"),
    ('path = "vehicle.stage[1].mass_flow_kg_s"\napplies_to = "both"\n'
     'distribution = { dist = "normal", mean = 1.0, sigma = 1.0 }',
     "puts probability outside the parameter's domain: vehicle.stage[1].mass_flow_kg_s, "
     "knowledge.vehicle.stage[1].mass_flow_kg_s (must be > 0): 0.159 (15.9 %); those runs (about 6 of 40) become "
     "invalid_input rows, not flown"),
    ('path = "vehicle.stage[1].min_throttle"\ndistribution = { dist = "uniform", low = 0.5, high = 1.5 }',
     "puts probability outside the parameter's domain: vehicle.stage[1].min_throttle with the other parameters "
     "nominal (must be <= 1): 0.5 (50 %); those runs (about 20 of 40) become invalid_input rows, not flown"),
]


@pytest.mark.parametrize("disp, text", WARNINGS, ids=["rule-propellant", "both", "rule-throttle"])
def test_the_campaigns_domain_warnings_word_for_word(tmp_path, disp, text):
    f = _campaign(tmp_path, disp)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        C.load_campaign(f)
    assert [str(x.message) for x in w if issubclass(x.category, C.DomainWarning)] == [
        f"{f}: dispersion[1].distribution: {text}"]
